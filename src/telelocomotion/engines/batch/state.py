"""The flat layouts: every record and state of the loop as one float64 vector.

A rollout's state is a handful of float64 rows, one per block, indexed by the module-level
constants below (numba folds them into the code). Flags and enums are stored as their values
(``Support``: 0 double, 1 left stance, 2 right stance; ``Fault`` and the safety layer's causes as
their bitmasks); an optional value of the classes (``None``) is NaN here. The names of
:data:`CTRL_FIELDS` are the fields of
:class:`~telelocomotion.control.controller.ControllerState` (flattened: ``pilot_lifted`` is two
flags, ``ref_state`` (the S2S block's) the ``s2s_*`` fields, ``robot_prev`` the previous
report's feet, ``last_robot`` the ``last_*`` fields), so a row converts to and from the
reference's state (:func:`controller_state_vector`) and the log's channel spec reads it by the
same names.

The vectors are built *from* the reference's records and objects (a fresh controller's state, a
fresh plant), never written out again here: the classes stay the source of every initial value
and parameter.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from telelocomotion.control.controller import ControllerParams, ControllerState, Fault
from telelocomotion.control.references.s2s import S2SReference, S2SState
from telelocomotion.ports import (
    FootMeasurement,
    FootState,
    HapticCommand,
    InterfaceMeasurement,
    RobotCommand,
    RobotState,
    Support,
)
from telelocomotion.robots.lip import RobotPlant
from telelocomotion.safety.device import SafetyLimits

__all__ = [
    "CTRL_FIELDS",
    "CTRL_PARAMS",
    "PLANT_FIELDS",
    "PLANT_PARAMS",
    "SAFETY_FIELDS",
    "SAFETY_PARAMS",
    "controller_params",
    "controller_state_vector",
    "haptic_command",
    "measurement",
    "measurement_vector",
    "namespace",
    "plant_params",
    "plant_state_vector",
    "robot_command",
    "robot_state",
    "robot_state_vector",
    "safety_params",
]

NAN = math.nan

# ---- the records on the ports --------------------------------------------------------------
MEAS_FIELDS = (
    "t_s", "com_x_m", "com_y_m", "com_vx_mps", "com_vy_mps",
    "left_x_m", "left_y_m", "left_height_m", "left_force_n",
    "right_x_m", "right_y_m", "right_height_m", "right_force_n",
    "cop_x_m", "cop_y_m",
)  # fmt: skip
"""InterfaceMeasurement, flattened in its own order."""
(M_T, M_X, M_Y, M_VX, M_VY, M_LX, M_LY, M_LH, M_LF, M_RX, M_RY, M_RH, M_RF, M_COPX,
 M_COPY) = range(len(MEAS_FIELDS))  # fmt: skip
N_MEAS = len(MEAS_FIELDS)

ROBOT_FIELDS = (
    "t_s", "com_x_m", "com_vx_mps", "com_y_m", "com_vy_mps",
    "left_x_m", "left_y_m", "left_z_m", "left_force_n",
    "right_x_m", "right_y_m", "right_z_m", "right_force_n",
    "support", "cop_x_m", "cop_y_m", "fell",
)  # fmt: skip
"""RobotState, flattened in its own order."""
(R_T, R_X, R_VX, R_Y, R_VY, R_LX, R_LY, R_LZ, R_LF, R_RX, R_RY, R_RZ, R_RF, R_SUPPORT, R_COPX,
 R_COPY, R_FELL) = range(len(ROBOT_FIELDS))  # fmt: skip
N_ROBOT = len(ROBOT_FIELDS)

CMD_FIELDS = RobotCommand._fields
(RC_COPX, RC_COPY, RC_SUPPORT, RC_SWX, RC_SWY, RC_SWZ) = range(len(CMD_FIELDS))
N_CMD = len(CMD_FIELDS)

HAP_FIELDS = HapticCommand._fields
(H_BX, H_SX, H_BY) = range(len(HAP_FIELDS))
N_HAP = len(HAP_FIELDS)

# ---- the controller ------------------------------------------------------------------------
CTRL_PARAMS = (
    "mh", "wh", "hh", "weight_h", "mr", "wr", "hr", "weight_r", "kx", "ky", "scale",
    "min_dsp", "unload", "min_phase", "lift_height", "down_height", "lift_share", "down_share",
    "deadband", "kxi", "blend", "s2s", "t_dsp", "max_step", "initial_step_time",
    "min_step_time", "max_step_time", "observer_tau", "use_disturbance", "share",
    "passivity_bound", "max_com_offset", "max_com_speed", "max_foot_height",
    "max_foot_force_share", "balance", "capture_margin", "min_foot_gap", "max_step_width",
    "own_steps", "own_step_time", "own_step_height", "max_ssp", "max_lift_wait", "half_l",
    "half_w", "sagittal_haptics", "virtual_spring",
)  # fmt: skip
"""ControllerParams as the controller's tick reads them (its ``_`` attributes)."""
(KP_MH, KP_WH, KP_HH, KP_WEIGHT_H, KP_MR, KP_WR, KP_HR, KP_WEIGHT_R, KP_KX, KP_KY, KP_SCALE,
 KP_MIN_DSP, KP_UNLOAD, KP_MIN_PHASE, KP_LIFT_HEIGHT, KP_DOWN_HEIGHT, KP_LIFT_SHARE,
 KP_DOWN_SHARE, KP_DEADBAND, KP_KXI, KP_BLEND, KP_S2S, KP_T_DSP, KP_MAX_STEP,
 KP_INITIAL_STEP_TIME, KP_MIN_STEP_TIME, KP_MAX_STEP_TIME, KP_OBSERVER_TAU,
 KP_USE_DISTURBANCE, KP_SHARE, KP_PASSIVITY_BOUND, KP_MAX_COM_OFFSET, KP_MAX_COM_SPEED,
 KP_MAX_FOOT_HEIGHT, KP_MAX_FOOT_FORCE_SHARE, KP_BALANCE, KP_CAPTURE_MARGIN, KP_MIN_FOOT_GAP,
 KP_MAX_STEP_WIDTH, KP_OWN_STEPS, KP_OWN_STEP_TIME, KP_OWN_STEP_HEIGHT, KP_MAX_SSP,
 KP_MAX_LIFT_WAIT, KP_HALF_L, KP_HALF_W, KP_SAGITTAL_HAPTICS,
 KP_VIRTUAL_SPRING) = range(len(CTRL_PARAMS))  # fmt: skip
N_CTRL_PARAMS = len(CTRL_PARAMS)

_S2S = tuple(f"s2s_{f}" for f in S2SState.__slots__)
CTRL_FIELDS = (
    "started", "fault", "pilot_lifted_left", "pilot_lifted_right", "pilot_support",
    "pilot_liftoff_t", "pilot_mid_x", "pilot_mid_y", "step_time_s", "pilot_steps", "xi_h",
    "ref_x", "ref_v", "ref_xi", "ref_xi_plus", "ref_x_plus", "ref_step_time",
    "ref_since_liftoff_s", *_S2S, "robot_support", "cmd_support", "robot_report_t",
    "prev_left_x", "prev_left_y", "prev_right_x", "prev_right_y", "landing_x", "landing_y",
    "robot_dsp_start_t", "robot_liftoff_t", "stance_x", "robot_mid_y", "swing_x0",
    "step_length", "robot_steps", "pilot_step_pending", "lift_wait_t", "own_step", "swing_y0",
    "own_steps", "xi_r_x", "xi_r_y", "f_ff", "f_fb", "f_y", "cop_cmd_x", "cop_cmd_y", "f_ext_x",
    "f_ext_y", "pc_energy_x", "pc_energy_y", "pc_t", "last_valid", "last_t", "last_x",
    "last_vx", "last_y", "last_vy", "last_fell",
)  # fmt: skip
"""ControllerState, flattened (see the module docstring)."""
(STARTED, FAULT, PILOT_LIFTED_LEFT, PILOT_LIFTED_RIGHT, PILOT_SUPPORT, PILOT_LIFTOFF_T,
 PILOT_MID_X, PILOT_MID_Y, STEP_TIME_S, PILOT_STEPS, XI_H, REF_X, REF_V, REF_XI, REF_XI_PLUS,
 REF_X_PLUS, REF_STEP_TIME, REF_SINCE_LIFTOFF_S, S2S_IN_SSP, S2S_P0, S2S_V0, S2S_T0, S2S_U,
 S2S_P_STAR, S2S_V_STAR, S2S_T_SSP, S2S_XI_NEXT, S2S_STEPS, S2S_X_WORLD, ROBOT_SUPPORT,
 CMD_SUPPORT, ROBOT_REPORT_T, PREV_LEFT_X, PREV_LEFT_Y, PREV_RIGHT_X, PREV_RIGHT_Y, LANDING_X,
 LANDING_Y, ROBOT_DSP_START_T, ROBOT_LIFTOFF_T, STANCE_X, ROBOT_MID_Y, SWING_X0, STEP_LENGTH,
 ROBOT_STEPS, PILOT_STEP_PENDING, LIFT_WAIT_T, OWN_STEP, SWING_Y0, OWN_STEPS, XI_R_X, XI_R_Y,
 F_FF, F_FB, F_Y, COP_CMD_X, COP_CMD_Y, F_EXT_X, F_EXT_Y, PC_ENERGY_X, PC_ENERGY_Y, PC_T,
 LAST_VALID, LAST_T, LAST_X, LAST_VX, LAST_Y, LAST_VY,
 LAST_FELL) = range(len(CTRL_FIELDS))  # fmt: skip
N_CTRL = len(CTRL_FIELDS)

# ---- the plant -----------------------------------------------------------------------------
PLANT_PARAMS = ("mass", "omega", "height", "weight", "half_l", "half_w", "fall_x", "fall_y")
"""RobotPlant's constants (its ``_`` attributes)."""
(PP_MASS, PP_OMEGA, PP_HEIGHT, PP_WEIGHT, PP_HALF_L, PP_HALF_W, PP_FALL_X,
 PP_FALL_Y) = range(len(PLANT_PARAMS))  # fmt: skip
N_PLANT_PARAMS = len(PLANT_PARAMS)

PLANT_FIELDS = (
    "t", "x", "vx", "y", "vy", "left_x", "left_y", "left_z", "right_x", "right_y", "right_z",
    "support", "cop_x", "cop_y", "fell", "touchdowns", "liftoffs", "stance_x", "x_stance",
    "error",
)  # fmt: skip
"""RobotPlant's attributes; ``error`` is 1 where the class would have raised (a stance switch
in the air): that rollout then stops."""
(P_T, P_X, P_VX, P_Y, P_VY, P_LX, P_LY, P_LZ, P_RX, P_RY, P_RZ, P_SUPPORT, P_COPX, P_COPY,
 P_FELL, P_TOUCHDOWNS, P_LIFTOFFS, P_STANCE_X, P_X_STANCE,
 P_ERROR) = range(len(PLANT_FIELDS))  # fmt: skip
N_PLANT = len(PLANT_FIELDS)

# ---- the device's safety layer and the hold policy -----------------------------------------
SAFETY_PARAMS = (
    "enabled", "haptics", "pilot_weight_n", "max_fx_bilateral_n", "max_fx_spring_n",
    "max_fy_bilateral_n", "max_fx_n", "max_fy_n", "slew_fx_bilateral_nps", "slew_fx_spring_nps",
    "slew_fy_bilateral_nps", "slew_fx_nps", "slew_fy_nps", "ramp_time_s", "watchdog_timeout_s",
    "min_load_fraction", "max_dt_s",
)  # fmt: skip
"""``enabled`` (0: the runner's ideal device, no layer), ``haptics`` (the enable level), then
SafetyLimits' fields in their order."""
(SP_ENABLED, SP_HAPTICS, SP_PILOT_WEIGHT, SP_MAX_FX_BIL, SP_MAX_FX_SPRING, SP_MAX_FY_BIL,
 SP_MAX_FX, SP_MAX_FY, SP_SLEW_FX_BIL, SP_SLEW_FX_SPRING, SP_SLEW_FY_BIL, SP_SLEW_FX,
 SP_SLEW_FY, SP_RAMP, SP_WATCHDOG, SP_MIN_LOAD, SP_MAX_DT) = range(len(SAFETY_PARAMS))  # fmt: skip
N_SAFETY_PARAMS = len(SAFETY_PARAMS)

SAFETY_FIELDS = (
    "t_s", "out_bx", "out_sx", "out_by", "gain", "estop_latched", "active",
    "restart_pending", "hold_ticks", "restarts", "first_hold_s", "last_valid_s", "plates_n",
    "faults", "limited_ticks",
)  # fmt: skip
"""SafetyState (``t_s`` NaN before the first step, ``active`` the causes' bitmask), the
Supervisor's counters, and the runner's watchdog inputs and counters."""
(S_T, S_OUT_BX, S_OUT_SX, S_OUT_BY, S_GAIN, S_LATCHED, S_ACTIVE, S_RESTART_PENDING,
 S_HOLD_TICKS, S_RESTARTS, S_FIRST_HOLD, S_LAST_VALID, S_PLATES, S_FAULTS,
 S_LIMITED_TICKS) = range(len(SAFETY_FIELDS))  # fmt: skip
N_SAFETY = len(SAFETY_FIELDS)

# ---- what a recorded tick holds (replay) ---------------------------------------------------
TICK_OUT = (
    ("robot", N_ROBOT), ("plant", N_PLANT), ("ctrl", N_CTRL), ("cmd", N_CMD),
    ("cmd_hap", N_HAP), ("hap", N_HAP), ("tick", 4), ("push", 2),
)  # fmt: skip
"""One recorded tick: the robot state the controller saw and the plant's state then, the
controller's state after its step, the robot command, the haptic command before and after the
device, ``(causes, gain, hold, stepped)``, the push."""
_OFF = np.cumsum([0] + [n for _, n in TICK_OUT])
(O_ROBOT, O_PLANT, O_CTRL, O_CMD, O_CMD_HAP, O_HAP, O_TICK, O_PUSH) = (int(o) for o in _OFF[:-1])
N_OUT = int(_OFF[-1])
OUT_SLICES = {
    name: slice(int(a), int(b)) for (name, _), a, b in zip(TICK_OUT, _OFF, _OFF[1:], strict=False)
}


# ---- from the reference's records ----------------------------------------------------------
def _opt(v: float | None) -> float:
    return NAN if v is None else float(v)


def controller_params(p: ControllerParams) -> np.ndarray:
    """The parameter row of a controller with parameters ``p``, read from the reference
    controller's own attributes (the values its tick reads)."""
    from telelocomotion.control.controller import TelelocomotionController

    c = TelelocomotionController(p)
    g, bal = p.gait, p.balance
    if c._bal is not None and bal.refused_lift_shift_s is not None:
        raise ValueError(
            "the batch engine does not port BalanceParams.refused_lift_shift_s (the full body's "
            "line-foot rule): run this controller with the reference engine"
        )
    if c._bal is not None and bal.plan_lift_cop:
        raise ValueError(
            "the batch engine does not port BalanceParams.plan_lift_cop (the full body's "
            "line-foot rule): run this controller with the reference engine"
        )
    if c._bal is not None and bal.predict_landing_delay:
        raise ValueError(
            "the batch engine does not port BalanceParams.predict_landing_delay (the full "
            "body's landing rule): run this controller with the reference engine"
        )
    v = {
        "mh": c._mh, "wh": c._wh, "hh": c._hh, "weight_h": c._weight_h, "mr": c._mr,
        "wr": c._wr, "hr": c._hr, "weight_r": c._weight_r, "kx": c._kx, "ky": c._ky,
        "scale": c._scale, "min_dsp": c._min_dsp, "unload": c._unload,
        "min_phase": c._min_phase, "lift_height": g.lift_height_m,
        "down_height": g.down_height_m, "lift_share": g.lift_force_share,
        "down_share": g.down_force_share, "deadband": c._db, "kxi": c._kxi,
        "blend": p.surrogate_form == "blend", "s2s": isinstance(c.reference, S2SReference),
        "t_dsp": c._t_dsp, "max_step": c._max_step,
        "initial_step_time": p.initial_step_time_s, "min_step_time": p.min_step_time_s,
        "max_step_time": p.max_step_time_s, "observer_tau": p.observer_tau_s,
        "use_disturbance": p.use_disturbance_estimate, "share": c._share,
        "passivity_bound": _opt(p.passivity_bound_j), "max_com_offset": p.max_com_offset_m,
        "max_com_speed": p.max_com_speed_mps, "max_foot_height": p.max_foot_height_m,
        "max_foot_force_share": p.max_foot_force_share, "balance": c._bal is not None,
        "capture_margin": bal.capture_margin_m, "min_foot_gap": bal.min_foot_gap_m,
        "max_step_width": bal.max_step_width_m, "own_steps": bal.own_steps,
        "own_step_time": bal.own_step_time_s, "own_step_height": bal.own_step_height_m,
        "max_ssp": _opt(bal.max_ssp_s), "max_lift_wait": bal.max_lift_wait_s,
        "half_l": c._half_l, "half_w": c._half_w,
        "sagittal_haptics": c._sagittal_haptics, "virtual_spring": c._virtual_spring,
    }  # fmt: skip
    ref = c.reference
    if isinstance(ref, S2SReference):  # the S2S block is built from the same three values
        assert (ref._omega, ref._t_dsp, ref._deadband) == (c._wh, c._t_dsp, c._db)
    return np.array([float(v[k]) for k in CTRL_PARAMS])


def controller_state_vector(s: ControllerState) -> np.ndarray:
    """The flat row of a :class:`ControllerState` (the inverse of :func:`namespace`'s view)."""
    out = np.empty(N_CTRL)
    prev, last = s.robot_prev, s.last_robot
    flat = {
        "pilot_lifted_left": s.pilot_lifted[0], "pilot_lifted_right": s.pilot_lifted[1],
        "robot_report_t": prev.t_s if prev else 0.0,  # the class derives it from robot_prev
        "prev_left_x": prev.left.x_m if prev else 0.0,
        "prev_left_y": prev.left.y_m if prev else 0.0,
        "prev_right_x": prev.right.x_m if prev else 0.0,
        "prev_right_y": prev.right.y_m if prev else 0.0,
        "last_valid": last is not None, "last_t": last.t_s if last else 0.0,
        "last_x": last.com_x_m if last else 0.0, "last_vx": last.com_vx_mps if last else 0.0,
        "last_y": last.com_y_m if last else 0.0, "last_vy": last.com_vy_mps if last else 0.0,
        "last_fell": last.fell if last else False,
    }  # fmt: skip
    # The S2S block's state (ControllerState.ref_state); the HWR block has none, and its rows
    # carry a fresh S2SState that nothing reads.
    s2s = s.ref_state if isinstance(s.ref_state, S2SState) else S2SState()
    for f in S2SState.__slots__:
        flat[f"s2s_{f}"] = getattr(s2s, f)
    for i, name in enumerate(CTRL_FIELDS):
        out[i] = _opt(flat[name] if name in flat else getattr(s, name))
    return out


def namespace(row: np.ndarray) -> SimpleNamespace:
    """A controller row as an object with ControllerState's attribute names (what the log's
    channel spec reads), the enums restored."""
    ns = SimpleNamespace(**{n: float(v) for n, v in zip(CTRL_FIELDS, row, strict=True)})
    ns.fault = Fault(int(ns.fault))
    ns.pilot_support = Support(int(ns.pilot_support))
    return ns


def plant_params(plant: RobotPlant) -> np.ndarray:
    """The constant row of a :class:`RobotPlant` (read from the plant)."""
    if plant.params.double_support_cop != "box":
        raise ValueError(
            f"the batch engine does not port RobotParams.double_support_cop = "
            f"{plant.params.double_support_cop!r} (the CoP in the feet's hull): run this plant "
            "with the reference engine"
        )
    p = plant
    return np.array([p._m, p._w, p._h, p._weight, p._half_l, p._half_w, p._fall_x, p._fall_y])


def plant_state_vector(plant: RobotPlant) -> np.ndarray:
    """The state row of a :class:`RobotPlant` (read from the plant)."""
    (lx, ly, lz), (rx, ry, rz) = plant.feet
    p = plant
    return np.array(
        [p.t, p.x, p.vx, p.y, p.vy, lx, ly, lz, rx, ry, rz, float(p.support), p.cop_x, p.cop_y,
         float(p.fell), p.touchdowns, p.liftoffs, p.stance_x, p.x_stance, 0.0],
        dtype=np.float64,
    )  # fmt: skip


def safety_params(limits: SafetyLimits | None, haptics: bool) -> np.ndarray:
    """The safety row: ``limits`` None is the runner's ideal device (``safety=False``)."""
    out = np.zeros(N_SAFETY_PARAMS)
    out[SP_HAPTICS] = float(haptics)
    if limits is not None:
        out[SP_ENABLED] = 1.0
        out[SP_PILOT_WEIGHT:] = [float(getattr(limits, f)) for f in SAFETY_PARAMS[2:]]
    return out


def safety_state_initial() -> np.ndarray:
    """INITIAL_SAFETY_STATE, a fresh Supervisor, and the runner's watchdog inputs before the
    first valid measurement (NaN: none yet)."""
    out = np.zeros(N_SAFETY)
    out[S_T] = out[S_FIRST_HOLD] = out[S_LAST_VALID] = out[S_PLATES] = NAN
    return out


# ---- records <-> vectors -------------------------------------------------------------------
def measurement_vector(m: InterfaceMeasurement) -> np.ndarray:
    lf, rf = m.left, m.right
    return np.array(
        [m.t_s, m.com_x_m, m.com_y_m, m.com_vx_mps, m.com_vy_mps, lf.x_m, lf.y_m, lf.height_m,
         lf.force_n, rf.x_m, rf.y_m, rf.height_m, rf.force_n, m.cop_x_m, m.cop_y_m],
        dtype=np.float64,
    )  # fmt: skip


def measurement(v: np.ndarray) -> InterfaceMeasurement:
    f = [float(x) for x in v]
    return InterfaceMeasurement(
        f[0], f[1], f[2], f[3], f[4], FootMeasurement(*f[5:9]), FootMeasurement(*f[9:13]),
        f[13], f[14],
    )  # fmt: skip


def robot_state_vector(r: RobotState) -> np.ndarray:
    lf, rf = r.left, r.right
    return np.array(
        [r.t_s, r.com_x_m, r.com_vx_mps, r.com_y_m, r.com_vy_mps, lf.x_m, lf.y_m, lf.z_m,
         lf.force_n, rf.x_m, rf.y_m, rf.z_m, rf.force_n, float(r.support), r.cop_x_m,
         r.cop_y_m, float(r.fell)],
        dtype=np.float64,
    )  # fmt: skip


def robot_state(v: np.ndarray) -> RobotState:
    f = [float(x) for x in v]
    return RobotState(
        f[0], f[1], f[2], f[3], f[4], FootState(*f[5:9]), FootState(*f[9:13]),
        Support(int(f[13])), f[14], f[15], bool(f[16]),
    )  # fmt: skip


def robot_command(v: np.ndarray) -> RobotCommand:
    f = [float(x) for x in v]
    return RobotCommand(f[0], f[1], Support(int(f[2])), f[3], f[4], f[5])


def haptic_command(v: np.ndarray) -> HapticCommand:
    return HapticCommand(float(v[0]), float(v[1]), float(v[2]))
