"""The controller node's parameter schema (ROS-free): every ControllerConfig field, then the
node's three extras.

The config fields are declared with dynamic typing: a per-axis key takes one number or a list of
six, and :meth:`ControllerConfig.from_mapping` checks every value with a message naming it (so no
ROS range here). The per-axis defaults are declared as lists of six.
"""

from __future__ import annotations

from hexa_runtime.params import Param

from .config import ControllerConfig

#: (unit, meaning) of each ControllerConfig field
_CONFIG = {
    "kp": ("N·m/rad", "proportional gain on the position error"),
    "ki": ("N·m/(rad·s)", "integral gain on the position error"),
    "kd": ("N·m·s/rad", "derivative gain, on the measured rate (not on the error)"),
    "kv": ("N·m·s/rad", "velocity feedforward (kd + viscous friction b)"),
    "ka": ("kg·m²", "acceleration feedforward (the inertia J less kd times the rate lag)"),
    "friction_ff": ("N·m", "Coulomb friction feedforward, times the smooth sign of v_sp"),
    "friction_ff_band": ("rad/s", "|v_sp| at which the Coulomb term reaches full size (> 0)"),
    "derivative_tau": ("s", "time constant of the derivative's filter (0: none)"),
    "effort_limit": ("N·m", "output saturation (> 0, <= 12: the target rejects more)"),
    "slew_limit": ("N·m/s", "rate limit of the output (> 0)"),
    "integrator_limit": ("N·m", "bound of the integral term ki·∫e (<= effort_limit)"),
    "ff_inertia": ("kg·m²", "the inertia in ka, taken out of it under effort feedforward"),
    "derivative_source": ("", "velocity: the drive's measured velocity; position: its difference"),
    "rate_hz": ("Hz", "loop rate of the node (1..10000)"),
    "enable_max_following_error": ("rad", "|setpoint - position| allowed on every axis to enable"),
    "max_following_error": ("rad", "a larger |setpoint - position| while ENABLED is a FAULT"),
    "max_setpoint_step": ("rad", "a larger setpoint change in one cycle is a FAULT"),
    "feedback_max_age": ("s", "drive states older than this are stale"),
    "feedback_stale_cycles": ("cycles", "stale cycles in a row while ENABLED before a FAULT"),
    "setpoint_max_age": ("s", "older setpoints are dropped: hold the last setpoint, v = a = 0"),
    "enable_timeout": ("s", "ENABLING without fresh feedback for this long gives up (DISABLED)"),
    "latency_compensation": ("", "predict measured positions and setpoints forward by their ages"),
    "align_setpoint": ("", "take the error against the setpoint at the feedback's stamp"),
    "setpoint_acceleration_from_velocity": ("", "derive a_sp from consecutive setpoints"),
    "effort_feedforward": ("", "add the setpoints' efforts (inverse dynamics) as feedforward"),
}

#: the node's own parameters (not in config/controller.yaml, whose loader rejects unknown keys)
NODE_EXTRAS = {
    "manage_bridge": Param(True, "enable/disable/e-stop the hil_bridge (and so the target) too"),
    "diagnostics_period": Param(1.0, "period of /diagnostics", "s"),
    "feedback_age_from_stamp": Param(
        True,
        "feedback age = now - the drive state's header stamp (its CAN receive time) when later "
        "than its DDS receive time: a backlog before the publish counts as age too (needs the "
        "bridge's clock = this one)",
    ),
}


def config_schema() -> dict[str, Param]:
    """The ControllerConfig fields as parameters, with their defaults."""
    defaults = ControllerConfig().as_ros_params()
    if set(defaults) != set(_CONFIG):  # a field added to ControllerConfig needs its text here
        raise KeyError(f"undescribed or stale: {sorted(set(defaults) ^ set(_CONFIG))}")
    return {
        name: Param(value, _CONFIG[name][1], _CONFIG[name][0], dynamic=True)
        for name, value in defaults.items()
    }


PARAMETERS: dict[str, Param] = {**config_schema(), **NODE_EXTRAS}
