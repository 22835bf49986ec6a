"""``regress BAG``: run the current code on a bag's recorded inputs and compare every output.

Three stages, each driven deterministically by the bag (no wall clock, no ROS graph), each with
the same ROS-free core its node runs:

* **ik**: the goals (``/hexa/goal_pose``, ``/hexa/goal_path``, ``/hexa/goal_trajectory``,
  given at their ``log_time``) go into :class:`~hexa_kinematics.goal_stream.GoalStream`, which is
  ticked at the stamp of every recorded ``/hexa/drive_setpoints``; compared: setpoint position,
  velocity and effort (the stream has the bag's dynamics: a lockstep bag's ``dynamics``
  metadata or a live bag's ik_service ``payload_*`` parameters), and the ``/hexa/goal_status``
  sequence (id, status, text).
* **bridge**: the recorded CAN frames ``/hexa/can/rx`` go through
  :class:`~hexa_hil_bridge.bridge_core.BridgeCore`'s decoder; each decoded feedback set is
  compared with the next recorded ``/hexa/drive_states`` (position, velocity, effort).
* **controller**: :class:`~hexa_controller.supervisor.Controller` is stepped at the ``log_time``
  of every recorded ``/hexa/drive_commands`` with the newest recorded setpoint and drive state
  (ages from their ``log_time``; the setpoints' efforts fed forward) and the recorded requests
  (``/hexa/controller/requests``); compared: the efforts.

Messages are taken in file order (the order they were written). Bags from the lockstep rig
(the golden bags) reproduce to float noise; bags recorded live carry the jitter of the real
loop (receipt times are the recorder's), so give them looser tolerances (``--tolerance``).

The code under test uses the current configuration: the package's controller.yaml (or
``--controller-config``), the default geometry (or ``--geometry``) and the ik_service motion
limits, with the overrides the bag's run metadata names (``ik_overrides``, e.g. the demo's yaw
rate) and then ``--ik-param``. Output: a table (per topic and field: samples, max and RMS
deviation, tolerance, first divergence time), ``--json FILE``; exit status 0 = no regression,
1 = regression, 2 = the bag or an argument is unusable.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hexa_controller.config import ControllerConfig, ControllerConfigError
from hexa_controller.supervisor import Controller, DriveStates, Setpoints
from hexa_hil_bridge.bridge_core import BridgeCore
from hexa_kinematics import Geometry
from hexa_kinematics.dynamics import DynamicsModel, Inertia, Payload
from hexa_kinematics.dynamics.feasibility import TorqueCheck
from hexa_kinematics.goal_outcome import MeasuredGoals
from hexa_kinematics.goal_stream import GoalStream, Waypoint
from hexa_kinematics.motion import MotionError, MotionLimits
from hexa_recording.bag_read import (
    BagReadError,
    Record,
    header_stamp,
    joint_values,
    recorded_parameters,
)
from hexa_recording.bag_read import read_bag as _read_bag

from .errors import BringupError
from .lockstep import REQUESTS_TOPIC, STATE_TOPIC, apply_request

#: goal topics and the kind of goal each carries
GOAL_KINDS = {"/hexa/goal_pose": "pose", "/hexa/goal_path": "path",
              "/hexa/goal_trajectory": "trajectory"}  # fmt: skip

#: Default absolute tolerances per topic field (units of the field).
DEFAULT_TOLERANCES: dict[str, float] = {
    "/hexa/drive_setpoints.position": 1e-9,  # rad
    "/hexa/drive_setpoints.velocity": 1e-7,  # rad/s
    "/hexa/drive_setpoints.effort": 1e-8,  # N·m (the inverse dynamics of the plan)
    "/hexa/drive_states.position": 1e-9,  # rad
    "/hexa/drive_states.velocity": 1e-9,  # rad/s
    "/hexa/drive_states.effort": 1e-9,  # N·m
    "/hexa/drive_commands.effort": 1e-6,  # N·m
    "/hexa/goal_status.mismatches": 0.0,  # count of (id, status, text) differences
}
GOALS = ("/hexa/goal_pose", "/hexa/goal_path", "/hexa/goal_trajectory")


class RegressError(BringupError):
    """The bag or an argument cannot be used (exit status 2)."""


@dataclass
class FieldStats:
    topic: str
    field: str
    tolerance: float
    n: int = 0
    max_dev: float = 0.0
    sum_sq: float = 0.0
    count_sq: int = 0
    first_divergence: float | None = None  # s from the bag start
    missing: int = 0  # recorded outputs the code did not produce, or the other way round

    def add(self, t: float, recorded: Sequence[float], produced: Sequence[float]) -> None:
        a = np.asarray(recorded, dtype=np.float64)
        b = np.asarray(produced, dtype=np.float64)
        self.n += 1
        if a.shape != b.shape:
            self.missing += 1
            if self.first_divergence is None:
                self.first_divergence = t
            return
        if a.size == 0:
            return
        d = np.abs(a - b)
        d = np.where(np.isnan(a) & np.isnan(b), 0.0, d)
        d = np.where(np.isnan(d), math.inf, d)
        m = float(d.max())
        self.max_dev = max(self.max_dev, m)
        self.sum_sq += float((d[np.isfinite(d)] ** 2).sum())
        self.count_sq += int(d.size)
        if m > self.tolerance and self.first_divergence is None:
            self.first_divergence = t

    def mismatch(self, t: float) -> None:
        self.n += 1
        self.missing += 1
        self.max_dev = max(self.max_dev, float(self.missing))
        if self.first_divergence is None:
            self.first_divergence = t

    @property
    def rms(self) -> float:
        return math.sqrt(self.sum_sq / self.count_sq) if self.count_sq else 0.0

    @property
    def ok(self) -> bool:
        return self.missing == 0 and self.max_dev <= self.tolerance

    def as_dict(self) -> dict[str, Any]:
        return {
            "topic": self.topic,
            "field": self.field,
            "samples": self.n,
            "max_deviation": self.max_dev,
            "rms_deviation": self.rms,
            "tolerance": self.tolerance,
            "first_divergence_s": self.first_divergence,
            "missing_or_extra": self.missing,
            "ok": self.ok,
        }


@dataclass
class Report:
    bag: str
    fields: dict[str, FieldStats] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def stat(self, topic: str, name: str, tolerances: dict[str, float]) -> FieldStats:
        key = f"{topic}.{name}"
        if key not in self.fields:
            self.fields[key] = FieldStats(topic, name, tolerances.get(key, 0.0))
        return self.fields[key]

    @property
    def ok(self) -> bool:
        return bool(self.fields) and all(f.ok for f in self.fields.values())

    def table(self) -> str:
        head = (
            f"{'topic.field':40} {'n':>7} {'max dev':>11} {'rms dev':>11} {'tol':>9} "
            f"{'first div s':>12}  "
        )
        lines = [f"regress {self.bag}", head + "result"]
        for key, f in self.fields.items():
            first = "-" if f.first_divergence is None else f"{f.first_divergence:.4f}"
            extra = f" ({f.missing} missing/extra)" if f.missing else ""
            lines.append(
                f"{key:40} {f.n:7d} {f.max_dev:11.3e} {f.rms:11.3e} {f.tolerance:9.1e} "
                f"{first:>12}  {'ok' if f.ok else 'REGRESSION'}{extra}"
            )
        lines += [f"note: {n}" for n in self.notes]
        lines.append("PASS: no regression" if self.ok else "FAIL: regression (see above)")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        return {
            "bag": self.bag,
            "ok": self.ok,
            "fields": [f.as_dict() for f in self.fields.values()],
            "notes": self.notes,
        }


# ---------------------------------------------------------------------- reading
# (the reader is hexa_recording.bag_read; these names stay importable from here)


def read_bag(path: Path) -> tuple[list[Record], dict[str, str]]:
    """hexa_recording.bag_read.read_bag, raising :class:`RegressError` (as it always did here)."""
    try:
        return _read_bag(path)
    except BagReadError as exc:
        raise RegressError(str(exc)) from None


def _waypoints(path_msg: Any) -> list[Waypoint]:
    out = []
    for ps in path_msg.poses:
        p, o = ps.pose.position, ps.pose.orientation
        out.append(
            Waypoint(
                (p.x, p.y, p.z), (o.x, o.y, o.z, o.w), header_stamp(ps.header), ps.header.frame_id
            )
        )
    return out


# ---------------------------------------------------------------------- stages
def _ik_stage(
    recs: list[Record], stream: GoalStream, rep: Report, tol: dict[str, float], t0: float
) -> None:
    expected_status: deque[Any] = deque()
    produced_status: deque[Any] = deque()
    seen_setpoints = False
    st_pos = rep.stat("/hexa/drive_setpoints", "position", tol)
    st_vel = rep.stat("/hexa/drive_setpoints", "velocity", tol)
    st_eff = rep.stat("/hexa/drive_setpoints", "effort", tol)
    st_goal = rep.stat("/hexa/goal_status", "mismatches", tol)
    # The statuses as ik_service publishes them (confirm_arrival): ends decided from the
    # recorded drive states' FK and the recorded controller state.
    measured = MeasuredGoals(stream, stream.geometry)
    for r in recs:
        t = r.log_ns * 1e-9
        m = r.msg
        if r.topic in GOAL_KINDS and measured.refusal():
            produced_status.extend(
                measured.events(stream.reject(GOAL_KINDS[r.topic], None, measured.refusal()), t)
            )
        elif r.topic == "/hexa/goal_pose":
            p, o = m.pose.position, m.pose.orientation
            ev = stream.pose_goal(
                t, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w), frame_id=m.header.frame_id
            )
            produced_status.extend(measured.events(ev, t))
        elif r.topic in ("/hexa/goal_path", "/hexa/goal_trajectory"):
            submit = stream.path_goal if r.topic == "/hexa/goal_path" else stream.trajectory_goal
            ev = submit(
                t, _waypoints(m), frame_id=m.header.frame_id, path_stamp=header_stamp(m.header)
            )
            produced_status.extend(measured.events(ev, t))
        elif r.topic == "/hexa/drive_states":
            q = joint_values(m, "position")
            if q:
                produced_status.extend(measured.drive_state(q, t))
        elif r.topic == STATE_TOPIC:
            produced_status.extend(measured.controller(m.data, t))
        elif r.topic == "/hexa/drive_setpoints":
            seen_setpoints = True
            sp = stream.tick(header_stamp(m.header))
            produced_status.extend(measured.events(sp.events, t))
            produced_status.extend(measured.check(t))
            st_pos.add(t - t0, joint_values(m, "position") or [], sp.angles)
            rec_vel = joint_values(m, "velocity")
            st_vel.add(t - t0, rec_vel if rec_vel else [], sp.velocity if rec_vel else [])
            rec_eff = joint_values(m, "effort")
            if rec_eff or sp.effort:  # recorded efforts must come again, and only those
                st_eff.add(t - t0, rec_eff or [], list(sp.effort))
        elif r.topic == "/hexa/goal_status":
            expected_status.append((t, m))
        while expected_status and produced_status:
            (te, e), g = expected_status.popleft(), produced_status.popleft()
            st_goal.n += 1
            if (e.goal_id.id, int(e.status), e.text) != (g.goal_id, int(g.status), g.text):
                st_goal.mismatch(te - t0)
                st_goal.n -= 1
                rep.notes.append(
                    f"goal_status at {te - t0:.4f} s: recorded {e.goal_id.id} {int(e.status)} "
                    f"{e.text!r}, now {g.goal_id} {int(g.status)} {g.text!r}"
                )
    for te, e in expected_status:
        st_goal.mismatch(te - t0)
        rep.notes.append(
            f"goal_status at {te - t0:.4f} s: recorded {e.goal_id.id} {e.text!r}, now none"
        )
    for g in produced_status:
        st_goal.mismatch(math.nan)
        rep.notes.append(f"goal_status: now {g.goal_id} {int(g.status)} {g.text!r}, not recorded")
    if not seen_setpoints:
        del (
            rep.fields["/hexa/drive_setpoints.position"],
            rep.fields["/hexa/drive_setpoints.velocity"],
        )
    if st_eff.n == 0:
        del rep.fields["/hexa/drive_setpoints.effort"]


def _bridge_stage(recs: list[Record], rep: Report, tol: dict[str, float], t0: float) -> None:
    core = BridgeCore()
    core.activate()
    produced: deque[Any] = deque()
    fields = {f: rep.stat("/hexa/drive_states", f, tol) for f in ("position", "velocity", "effort")}
    any_rx = False
    for r in recs:
        if r.topic == "/hexa/can/rx":
            any_rx = True
            m = r.msg
            s = core.on_frame(
                int(m.id), bytes(m.data), header_stamp(m.header), is_error=bool(m.is_error)
            )
            if s is not None:
                produced.append(s)
        elif r.topic == "/hexa/drive_states":
            if not any_rx:
                continue
            t = r.log_ns * 1e-9 - t0
            if not produced:
                fields["position"].mismatch(t)
                continue
            s = produced.popleft()
            for f, got in (
                ("position", s.positions),
                ("velocity", s.velocities),
                ("effort", s.efforts),
            ):
                rec = joint_values(r.msg, f)
                fields[f].add(t, rec if rec is not None else [], got)
    for _ in produced:
        fields["position"].mismatch(math.nan)
    if not any_rx:
        for f in ("position", "velocity", "effort"):
            del rep.fields[f"/hexa/drive_states.{f}"]
        rep.notes.append("no /hexa/can/rx in the bag: the bridge stage did not run")


def _stamp_or_none(m: Any) -> float | None:
    """A message's header stamp in s (None if zero), as the controller node reads it."""
    st = m.header.stamp
    return header_stamp(m.header) if st.sec or st.nanosec else None


def _controller_stage(
    recs: list[Record], ctrl: Controller, rate: float, rep: Report, tol: dict[str, float], t0: float
) -> None:
    st = rep.stat("/hexa/drive_commands", "effort", tol)
    nominal = 1.0 / rate
    # (positions, velocities, log time, header stamp or None, efforts or None)
    setpoint: (
        tuple[list[float], list[float] | None, float, float | None, list[float] | None] | None
    ) = None
    state: tuple[list[float], list[float], float, float | None] | None = None
    last_t: float | None = None
    for r in recs:
        t = r.log_ns * 1e-9
        m = r.msg
        if r.topic == REQUESTS_TOPIC:
            apply_request(ctrl, str(m.data))
        elif r.topic == "/hexa/drive_setpoints":
            pos = joint_values(m, "position")
            if pos:
                setpoint = (
                    pos, joint_values(m, "velocity") or None, t, _stamp_or_none(m),
                    joint_values(m, "effort") or None,
                )  # fmt: skip
        elif r.topic == "/hexa/drive_states":
            pos, vel = joint_values(m, "position"), joint_values(m, "velocity")
            if pos and vel:
                state = (pos, vel, t, _stamp_or_none(m))
        elif r.topic == "/hexa/drive_commands":
            dt = nominal if last_t is None else t - last_t
            if abs(dt - nominal) < 1e-7:
                dt = nominal  # ns rounding of the stamps
            last_t = t
            sp = (
                None
                if setpoint is None
                else Setpoints(
                    setpoint[0], setpoint[1], None, t - setpoint[2], setpoint[3], setpoint[4]
                )
            )
            ds = None if state is None else DriveStates(state[0], state[1], t - state[2], state[3])
            cmd = ctrl.update(sp, ds, dt)
            st.add(t - t0, joint_values(m, "effort") or [], cmd.efforts)
    if st.n == 0:
        del rep.fields["/hexa/drive_commands.effort"]


def regress(
    bag: Path,
    *,
    controller_config: ControllerConfig | None = None,
    geometry: Geometry | None = None,
    ik_params: dict[str, float] | None = None,
    tolerances: dict[str, float] | None = None,
) -> Report:
    recs, meta = read_bag(bag)
    tol = {**DEFAULT_TOLERANCES, **(tolerances or {})}
    rep = Report(str(bag))
    t0 = recs[0].log_ns * 1e-9
    overrides: dict[str, float] = {}
    if "ik_overrides" in meta:
        overrides.update(json.loads(meta["ik_overrides"]))
    # A live recording: the motion limits the ik_service node actually ran with.
    limit_names = {f.name for f in dataclasses.fields(MotionLimits)}
    for key, value in recorded_parameters(meta, "/ik_service").items():
        if key in limit_names:
            overrides[key] = value
    overrides.update(ik_params or {})
    try:
        limits = MotionLimits.from_mapping(overrides)
    except MotionError as exc:
        raise RegressError(f"IK limits: {exc}") from None
    cfg = controller_config
    if cfg is None:
        cfg = ControllerConfig.from_yaml(default_controller_config())
        live = recorded_parameters(meta, "/controller")
        if live:  # the controller's own parameters, as it ran
            known = {f.name for f in dataclasses.fields(ControllerConfig)}
            try:
                cfg = ControllerConfig.from_mapping({k: v for k, v in live.items() if k in known})
            except ValueError as exc:
                raise RegressError(f"the bag's /controller parameters: {exc}") from None
    g = geometry or Geometry.default()
    rate = float(cfg.rate_hz)
    topics = {r.topic for r in recs}
    if topics & set(GOALS) or "/hexa/drive_setpoints" in topics:
        model = _dynamics(meta, g)
        torque = None if model is None else TorqueCheck.of(model)
        _ik_stage(recs, GoalStream(g, limits, rate, torque=torque), rep, tol, t0)
    _bridge_stage(recs, rep, tol, t0)
    if "/hexa/drive_commands" in topics:
        _controller_stage(recs, Controller(cfg), rate, rep, tol, t0)
        if REQUESTS_TOPIC not in topics:
            rep.notes.append(f"no {REQUESTS_TOPIC} in the bag: the controller was never enabled")
    if not rep.fields:
        raise RegressError(f"{bag}: none of the suite's output topics is in the bag")
    return rep


def _dynamics(meta: dict[str, str], g: Geometry) -> DynamicsModel | None:
    """The IK core's dynamics as the bag was made: a lockstep bag's ``dynamics`` metadata, or
    a live recording's ik_service ``payload_*`` parameters; None: the bag has no efforts."""
    spec: dict[str, Any] | None = None
    if "dynamics" in meta:
        spec = json.loads(meta["dynamics"])
    else:
        live = recorded_parameters(meta, "/ik_service")
        if "payload_mass" in live:
            spec = {k: live[k] for k in ("payload_mass", "payload_com", "payload_inertia")
                    if k in live}  # fmt: skip
    if spec is None:
        return None
    try:
        inertia = spec.get("payload_inertia") or (0.0,) * 6
        pay = Payload(float(spec["payload_mass"]), tuple(spec.get("payload_com", (0, 0, 0))),
                      tuple(inertia))  # fmt: skip
        return DynamicsModel(g, Inertia.default()).with_payload(pay)
    except (KeyError, TypeError, ValueError) as exc:
        raise RegressError(f"the bag's dynamics ({spec}): {exc}") from None


def default_controller_config() -> Path:
    try:
        from ament_index_python.packages import get_package_share_directory

        p = Path(get_package_share_directory("hexa_controller")) / "config" / "controller.yaml"
        if p.is_file():
            return p
    except Exception:  # noqa: BLE001 - not installed through ament: the source tree
        pass
    import hexa_controller

    return Path(hexa_controller.__file__).resolve().parents[1] / "config" / "controller.yaml"


def _key_value(text: str, what: str) -> tuple[str, float]:
    key, sep, value = text.partition("=")
    try:
        if not sep:
            raise ValueError
        return key.strip(), float(value)
    except ValueError:
        raise RegressError(f"{what} {text!r}: expected NAME=NUMBER") from None


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="regress",
        description="Drive the current code with a bag's recorded inputs (lockstep, no wall clock) "
        "and compare every output topic with the recorded one.",
    )
    ap.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="MCAP file(s)")
    ap.add_argument("--json", type=Path, help="write the report(s) as JSON here")
    ap.add_argument(
        "--controller-config", type=Path, help="controller YAML (default: the package's)"
    )
    ap.add_argument("--geometry", type=Path, help="geometry YAML (default: the package's)")
    ap.add_argument(
        "--ik-param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="an ik_service motion limit, e.g. angular_velocity=1.0",
    )
    ap.add_argument(
        "--tolerance",
        action="append",
        default=[],
        metavar="TOPIC.FIELD=VALUE",
        help="e.g. /hexa/drive_commands.effort=0.01 (defaults: see --list-tolerances)",
    )
    ap.add_argument("--list-tolerances", action="store_true")
    a = ap.parse_args(argv)
    if a.list_tolerances:
        for k, v in DEFAULT_TOLERANCES.items():
            print(f"{k} = {v:g}")
        return 0
    try:
        tolerances = dict(_key_value(t, "--tolerance") for t in a.tolerance)
        unknown = sorted(set(tolerances) - set(DEFAULT_TOLERANCES))
        if unknown:
            raise RegressError(
                f"--tolerance: unknown {unknown}; known: {sorted(DEFAULT_TOLERANCES)}"
            )
        ik = dict(_key_value(t, "--ik-param") for t in a.ik_param)
        cfg = ControllerConfig.from_yaml(a.controller_config) if a.controller_config else None
        geo = Geometry.from_yaml(a.geometry) if a.geometry else None
        reports = []
        for bag in a.bags:
            if not bag.is_file():
                raise RegressError(f"{bag}: no such file")
            rep = regress(
                bag, controller_config=cfg, geometry=geo, ik_params=ik, tolerances=tolerances
            )
            print(rep.table())
            reports.append(rep)
    except (RegressError, ControllerConfigError, ValueError) as exc:
        print(f"regress: {exc}", file=sys.stderr)
        return 2
    if a.json:
        a.json.write_text(json.dumps([r.as_dict() for r in reports], indent=2))
    return 0 if all(r.ok for r in reports) else 1


if __name__ == "__main__":
    raise SystemExit(main())
