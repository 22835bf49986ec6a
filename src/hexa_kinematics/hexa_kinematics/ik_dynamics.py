"""ik_service's dynamics: the payload parameters set at run time and ``/hexa/check_payload``.

A thin ROS shell: the parameter callback checks ``inertia_file``, ``payload_mass``,
``payload_com``, ``payload_inertia`` and ``torque_stretch`` together with
:func:`~.ik_service_config.read_inertia` (a bad value is refused with the reason in the
``SetParametersResult``, and nothing changes), then hands the new model to the goal stream:
every goal planned from then on is checked with it and the held effort is its gravity torque.
The service answers with :func:`~.dynamics.capacity.hold_report` and, for a path, the planner
with the torque check (:func:`~.goal_plans.plan_waypoints`), as a goal would be planned.
"""

from __future__ import annotations

import math
import time
from typing import Any

from rcl_interfaces.msg import SetParametersResult

from hexa_msgs_py.srv import CheckPayload

from .dynamics.capacity import hold_report
from .dynamics.feasibility import TorqueCheck
from .dynamics.model import DynamicsModel, Payload
from .goal_plans import Waypoint, plan_waypoints
from .ik_service_config import RUNTIME_PARAMETERS, ConfigError, IkServiceConfig, read_inertia

__all__ = ["IkDynamics"]


class IkDynamics:
    """The payload of ``node`` (an IkServiceNode): parameters and the capacity service."""

    def __init__(self, node: Any, config: IkServiceConfig) -> None:
        self.node = node
        self.model = DynamicsModel(config.geometry, config.inertia)
        self.stretch = config.torque_stretch
        self.changes = 0  #: payload changes applied at run time
        node.stream.set_torque_check(TorqueCheck.of(self.model, self.stretch))
        node.add_on_set_parameters_callback(self._on_set)
        node.create_service(CheckPayload, "/hexa/check_payload", self._srv_check)

    def _on_set(self, params: list[Any]) -> SetParametersResult:
        changed = {p.name: p.value for p in params if p.name in RUNTIME_PARAMETERS}
        if not changed:
            return SetParametersResult(successful=True)
        values = {n: self.node.get_parameter(n).value for n in RUNTIME_PARAMETERS}
        values.update(changed)
        try:
            if not isinstance(values["torque_stretch"], bool):
                raise ConfigError("parameter torque_stretch: must be true or false")
            for name in ("payload_com", "payload_inertia"):
                values[name] = list(values[name])
            model = DynamicsModel(self.model.geometry, read_inertia(values))
        except (ConfigError, ValueError, TypeError) as exc:
            reason = str(exc) or type(exc).__name__
            self.node.get_logger().warning(f"parameters refused: {reason}")
            return SetParametersResult(successful=False, reason=reason)
        self.model, self.stretch = model, bool(values["torque_stretch"])
        self.node.stream.set_torque_check(TorqueCheck.of(model, self.stretch))
        self.changes += 1
        pay = model.inertia.payload
        self.node.get_logger().info(
            f"payload {pay.mass:g} kg at {list(pay.com)} m (hexa_platform), torque_stretch "
            f"{self.stretch}: used by every goal from now on"
        )
        return SetParametersResult(successful=True)

    def _srv_check(
        self, req: CheckPayload.Request, res: CheckPayload.Response
    ) -> CheckPayload.Response:
        try:
            com = (req.payload_com.x, req.payload_com.y, req.payload_com.z)
            positions = [(p.position.x, p.position.y, p.position.z) for p in req.poses]
            quats = [(p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w)
                     for p in req.poses]
            if not positions:
                raise ValueError("no poses given")
            rep = hold_report(self.model, positions, quats, req.payload_mass, com)
            res.feasible, res.message = rep.feasible, rep.message
            res.max_payload, res.worst_drive = rep.max_payload, rep.worst_drive
            res.worst_torque = rep.worst_torque
            if rep.feasible and req.along_path:
                self._check_path(req, positions, quats, com, res)
        except Exception as exc:  # noqa: BLE001 - every bad request is answered, never raised
            res.feasible, res.message = False, str(exc) or type(exc).__name__
            res.max_payload, res.worst_torque = math.nan, math.nan
        return res

    def _check_path(
        self, req: CheckPayload.Request, positions: list[Any], quats: list[Any], com: Any,
        res: CheckPayload.Response,
    ) -> None:
        """Plan the path through the poses from the current setpoint, as a goal, with the
        payload asked about, and check its torques (no stretching: the answer is for the
        motion at the node's limits)."""
        stream = self.node.stream
        model = self.model.with_payload(Payload.point(req.payload_mass, com))
        waypoints = [Waypoint(p, q) for p, q in zip(positions, quats, strict=True)]
        start, angles, twist = stream._start_state(time.monotonic())
        try:
            traj = stream.planner(
                plan_waypoints, "path", stream.geometry, stream.limits, stream.dt, waypoints,
                "", 0.0, start, angles, twist, TorqueCheck.of(model),
            )  # fmt: skip
        except ValueError as exc:
            res.feasible, res.message = False, f"along the path: {exc}"
            return
        assert traj.efforts is not None
        k, d = divmod(int(abs(traj.efforts).argmax()), 6)
        from .geometry import JOINT_NAMES

        res.worst_drive, res.worst_torque = JOINT_NAMES[d], float(abs(traj.efforts[k, d]))
        res.message = (
            f"{res.message}; along the path ({traj.duration:.3f} s from the current setpoint): "
            f"worst {res.worst_torque:.3f} N·m on {res.worst_drive} at t = {k * traj.dt:.3f} s"
        )
