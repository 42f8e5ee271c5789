"""The telelocomotion controller: what ran on the paper's real-time computer (``block_diagram``).

Each tick, :meth:`TelelocomotionController.step` takes what the interface measured and the robot's
state, and returns the robot command and the haptic command. It holds no clock (time comes from
the records' ``t_s``), never sleeps, and does not know whether the pilot and robot behind its
ports are simulated, replayed or real. It composes the foundation's laws and writes none itself
(it calls their kernels, which check nothing: :meth:`check_measurement` and the parameter records
validate its inputs once, at its boundary):

1. pilot gait state machine with hysteresis (:mod:`telelocomotion.laws.gait`) and the step-time
   estimate ``T_s`` (previous single-support duration; section ``implementation``);
2. the walking reference block (:mod:`telelocomotion.control.references`: the paper's HWR-LIPM,
   ``endofstepCoM`` .. ``DCMtrajclosedform``, or the follow-up's S2S), after the DCM surrogate,
   with the elongation of ``T_s``;
3. the bilateral laws: sagittal ``robotfeedforward``, ``robotfeedback``, ``HMIforce``,
   ``virtualspringeq``; frontal after Ramos & Kim 2018 (:mod:`telelocomotion.laws.bilateral`);
4. the step-length law ``steplengtheqfinal``, the reference's own step placement, continuously
   in the swing;
5. the robot gait state machine (equations.md section 4) and the swing-foot targets (section 5).
   It commands a phase and reads what the robot did: the frames below latch when
   ``RobotState.support`` changes (:meth:`TelelocomotionController._observe_support`), not when
   a change is commanded, and a foot is lifted once the robot's own contact force on it is low.

Frames: the pilot's CoM is read from its feet midpoint (latched at each pilot touch-down), the
robot's sagittal DCM from its stance foot (latched at each robot lift-off), its frontal DCM from
its feet midpoint (latched at each robot touch-down). So shifting the pilot in the interface or
the robot in the world changes nothing.

Step phase: the reference's step starts when the *robot* lifts off, which it does when the pilot
lifts the matching foot. The reference reset (``begofstepCoM``) and the robot's stance-frame reset
(``discretemap``) then happen on the same tick, which is what ``steplengtheq`` assumes. In double
support the reference sits at its end of step (it tracks the pilot's DCM, the lab's choice) and
the feedforward is off.

Safety: a measurement that is non-finite, missing or out of range, or a robot state that is not
finite, raises a :class:`Fault` flag and gives the safe reaction: zero haptic force, and the
robot brought to and held in double support with its CoP on its own capture point. A fallen
robot gets the same reaction, flagged ``ROBOT_FELL``. Nothing raises and no NaN leaves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntFlag
from typing import Any

from telelocomotion._records import to_plain
from telelocomotion._validate import finite, nonnegative, positive
from telelocomotion.control.observers import LipPushObserver
from telelocomotion.control.references import REFERENCES as REFERENCE_BLOCKS
from telelocomotion.control.references import (
    SURROGATE_DEFAULTS,
    ReferenceSetup,
    WalkingReference,
)
from telelocomotion.control.references.hwr import (
    dcm_surrogate,
    dcm_surrogate_blend,
)
from telelocomotion.laws.bilateral import (
    frontal_robot_force,
    hmi_force,
    passivity_limit,
    robot_feedback,
    robot_feedforward,
    virtual_spring,
)
from telelocomotion.laws.gait import GaitParams, foot_lifted
from telelocomotion.laws.lipm import contact_force, cop_for_force, dcm
from telelocomotion.laws.step_placement import (
    guarded_cop,
    lateral_step_target,
    predicted_dcm,
    step_length_closed_loop,
    support_exit,
    swing_blend,
)
from telelocomotion.laws.support import lift_cop, project, support_polygon
from telelocomotion.params import HUMAN, TELLO, Body
from telelocomotion.ports import (
    ZERO_HAPTICS,
    HapticCommand,
    InterfaceMeasurement,
    ReducedModel,
    RobotCommand,
    RobotState,
    Side,
    Support,
)

__all__ = [
    "BalanceParams",
    "ControllerParams",
    "ControllerState",
    "Fault",
    "TelelocomotionController",
    "safe_robot_command",
]

DOUBLE = Support.DOUBLE
REFERENCES = tuple(REFERENCE_BLOCKS)
"""The human walking references ``ControllerParams.reference`` chooses from."""
SURROGATES = ("auto", "paper", "blend")
"""The DCM surrogates ``ControllerParams.dcm_surrogate_form`` chooses from (``"auto"``: the
reference's own, ``references.SURROGATE_DEFAULTS``)."""
REACH_SHARE = 0.8
"""Share of the longest step (``BalanceParams.max_step_width_m`` sideways, ``max_step_m``
forward) past which a robot in single support lands at once rather than wait for its pilot."""
OWN_STEP_EXIT_X_M = 0.10
"""How far the sagittal DCM may lie outside the double support before the robot steps on its
own, m. A walking robot's DCM runs ahead of its front toe by up to ``v/omega_R`` (0.085 m at
the paper's 0.36 m/s) in every double support, and the pilot's next lift comes within tens of
ms; only a DCM further out than that needs a step of the robot's own."""


PLAN_DT_S = 0.02
PLAN_HORIZON_S = 0.3
"""The times ``BalanceParams.plan_lift_cop`` tries, s: 0.02, 0.04, ... 0.30 (as long as the
default pilot's 0.07 s double support and 0.23 s single support together)."""


class Fault(IntFlag):
    """Why the controller fell back to its safe reaction this tick (bitmask, 0 = healthy)."""

    NONE = 0
    NON_FINITE = 1
    """A measured value is NaN or infinite."""
    MISSING = 2
    """A measured value is absent (None or not a number)."""
    OUT_OF_RANGE = 4
    """A measured value is finite but outside the physical envelope (ControllerParams)."""
    ROBOT_STATE = 8
    """The robot state is not finite."""
    ROBOT_FELL = 16
    """The robot reports a fall."""


@dataclass(frozen=True, slots=True)
class BalanceParams:
    """The robot's own balance: what it does when copying the pilot would make it fall.

    Not in the paper. The paper's robot is slaved to the pilot: it lifts a foot only when the
    pilot lifts the matching one and it has unloaded it, lands when the pilot lands, and places
    its swing foot where the pilot's went, scaled. Over the pilot population that loses the
    robot sideways (``docs/robustness.md``: narrow copied stances, crossed feet, slow cadences,
    side-stepping pilots, sideways pushes). Each rule below only acts when the robot's own
    frontal or sagittal DCM says it must, so the default pilot's runs keep the paper's
    behaviour (``docs/reproduction.md`` gives the figures). ``enabled = false`` switches them
    all off (the paper's robot).
    """

    enabled: bool = True
    capture_margin_m: float = 0.02
    """Lateral capture placement (:func:`~telelocomotion.laws.step_placement.lateral_step_target`):
    the swing foot lands far enough out that the DCM predicted for touch-down lies this far
    inside the double support's outer edge. Negative: off."""
    min_foot_gap_m: float = 0.04
    """Closest lateral distance between the feet' centres, m: a 3 cm foot plus 1 cm (no crossed
    or colliding feet, whatever the pilot's feet do)."""
    max_step_width_m: float = 0.25
    """Widest lateral placement from the stance foot, m (hip-roll reach, about 0.45 h_R)."""
    own_steps: bool = True
    """A step the robot takes on its own when its DCM leaves the double support (where the
    CoP can no longer hold it: :func:`~telelocomotion.laws.step_placement.support_exit`), with the
    foot on the side it leaves by, or when in single support its DCM passes the stance foot's
    outer edge (it lands at once and then steps with the other foot)."""
    own_step_time_s: float = 0.20
    """Duration of such a step, s (about the default pilot's 0.23 s single support)."""
    own_step_height_m: float = 0.03
    """Swing height of such a step, m."""
    max_ssp_s: float | None = None
    """Longest robot single support, s: the robot lands then even if the pilot has not; None:
    no limit (the default). By dynamic similarity (time scales by 1/omega, equations.md
    section 1) 0.30 s of Tello is 0.44 s of the paper's pilot, and over a longer single support
    the robot's frontal DCM error grows more than ``e^{omega_R 0.3} = 3.5`` times on a 3 cm
    foot; the follow-up (Humanoids 2023) ran the robot's swing at 0.6 of the pilot's. Measured
    with the other rules on (20 sampled pilots, ``docs/robustness.md``): 0.30 s is not needed
    stepping in place (0 falls either way) and costs a fall walking, where the robot, landed
    early, stands in double support while its DCM runs ahead until the pilot's next lift."""
    max_lift_wait_s: float = 0.15
    """Longest the robot waits, once the pilot has lifted a foot, for the lever-rule unload
    (``robot_unload_n``) before it lifts anyway, provided its DCM is inside its support: the
    lateral capture placement then catches the sway that the lift starts. 0.03 s for the full
    body (``robots/mujoco/config.py``), which unloads a commanded foot itself."""

    refused_lift_shift_s: float | None = None
    """Line feet (issue 9, round seven): in double support, while the pilot stands on one foot
    and the robot's lift onto the matching foot is refused because the frontal DCM lies too far
    from it on the swing side (:meth:`TelelocomotionController._frontal_lift_gap`), with the
    feet at least ``REACH_SHARE max_step_width_m`` apart and the sagittal DCM already out of
    the feet's span, the frontal CoP is moved at least as far toward the foot to be lifted as
    brings the DCM over the stance foot in this many seconds under ``dot xi = omega (xi - p)``
    (eq. ``LIPeqmain``; at most to that foot's outer edge), so the lift becomes admissible
    instead of the robot waiting while its sagittal DCM runs off. None: off (the default; the
    LIP's runs are unchanged); 0.1 for the full body (``robots/mujoco/config.py``).
    ``docs/reproduction.md``, "Round seven", gives the measurements."""

    plan_lift_cop: bool = False
    """Line feet (issue 9, round eight): in double support the CoP command is kept to the
    CoPs the two feet can realise (the convex hull of their soles, ``laws.support``: the
    command clipped to the hull's box, then projected onto it), and, while the pilot stands on
    one foot and the robot's lift onto the matching foot is refused (:meth:`_can_lift` or
    :meth:`_sagittal_reach_ok`), it is the CoP of the hull that makes that lift admissible
    soonest, on both axes at once (:func:`~telelocomotion.laws.support.lift_cop`, within
    :data:`PLAN_HORIZON_S`; of those, the one nearest the laws' command clamped to the hull's
    box): the frontal DCM within :data:`REACH_SHARE` of the distance :meth:`_can_lift` admits
    (:meth:`_frontal_admissible_m`), the sagittal within the distance
    :meth:`_sagittal_reach_ok` admits, at its limit (not a share of it: the sagittal check
    never refused a planned tick in round eight's runs). The feet are taken as axis-aligned
    rectangles (the LIP plant's; the full body's feet can yaw a little). With staggered line feet a
    CoP that moves the DCM sideways moves it forward or back too, so the two planes' laws,
    each clipped on its own axis, ask for CoPs no pair of feet has, and the robot waits in
    double support while its sagittal DCM runs ahead. It acts after
    ``refused_lift_shift_s`` and overrides it when it finds a CoP. False: off (the default;
    the LIP's runs are unchanged); True for the full body (``robots/mujoco/config.py``).
    ``docs/reproduction.md``, "Round eight", gives the measurements."""

    predict_landing_delay: bool = False
    """Aim the lateral capture placement at the frontal DCM predicted for when the robot will
    report the touch-down, not for when it is commanded (issue 9, round nine). The prediction's
    horizon (:func:`~telelocomotion.laws.step_placement.predicted_dcm`, eq. ``LIPeqmain``)
    gains the delay from the last touch-down command to the robot's report of it, measured on
    the robot (:attr:`ControllerState.landing_delay_s`). While the foot comes down, the target
    is aimed again at the DCM predicted for the rest of that delay (outward only, as
    :func:`~telelocomotion.laws.step_placement.lateral_step_target` always is). On the LIP
    plant the measured delay is 0 (it lands over the tick after the command, and a support
    change is dated at the report before the one that shows it), so the option changes
    nothing there; the full body's foot still has to come down, 20 to 70 ms in which its
    frontal DCM moves up to several centimetres. False: off (the default; the batch engine
    refuses it); True for the full body (``robots/mujoco/config.py``).
    ``docs/reproduction.md``, "Round nine", gives the measurements."""

    def __post_init__(self) -> None:
        finite("capture_margin_m", self.capture_margin_m)
        nonnegative("min_foot_gap_m", self.min_foot_gap_m)
        positive("max_step_width_m", self.max_step_width_m)
        positive("own_step_time_s", self.own_step_time_s)
        nonnegative("own_step_height_m", self.own_step_height_m)
        if self.max_ssp_s is not None:
            positive("max_ssp_s", self.max_ssp_s)
        positive("max_lift_wait_s", self.max_lift_wait_s)
        if self.refused_lift_shift_s is not None:
            positive("refused_lift_shift_s", self.refused_lift_shift_s)
        if self.max_step_width_m <= self.min_foot_gap_m:
            raise ValueError("max_step_width_m must exceed min_foot_gap_m")


@dataclass(frozen=True, slots=True)
class ControllerParams:
    """Gains, assumptions and validation limits. Defaults: equations.md and the lab's values."""

    human: Body = HUMAN
    robot: Body = TELLO
    gait: GaitParams = field(default_factory=GaitParams)
    balance: BalanceParams = field(default_factory=BalanceParams)
    kx_per_weight: float = 5.0
    """Sagittal feedback gain ``K_x = c m_R g``: c (lab 3 to 15)."""
    ky_per_weight: float = 5.0
    """Frontal feedback gain ``K_y = c m_R g``: c (lab 1.5 to 25)."""
    dcm_deadband_m: float = 0.05
    """Dead-band past which the pilot CoM stands in for its DCM, m (lab 0.05 or 0.10)."""
    dcm_surrogate_gain: float | None = None
    """``K_xi`` of the surrogate ``xi := K_xi x_H`` (lab 1.0 to 2.0); None: the reference's own
    (``references.SURROGATE_DEFAULTS``: 1.0 for the HWR-LIPM, 1.5 for the S2S reference) when
    the form is ``"auto"`` too, else the paper's 1.0. :attr:`surrogate_gain` is the value used."""
    dcm_surrogate_form: str = "auto"
    """``"paper"``: the paper's surrogate, which jumps from ``xi_H`` to ``K_xi x_H`` at the
    band's edge (:func:`~telelocomotion.control.references.hwr.dcm_surrogate`); ``"blend"``: a
    continuous form that blends from one to the other over a second band's width
    (:func:`~telelocomotion.control.references.hwr.dcm_surrogate_blend`); ``"auto"``: the
    reference's own (the paper's for the HWR-LIPM, the blend for the S2S reference) when the
    gain is unset too, else the paper's. :attr:`surrogate_form` is the form used."""
    reference: str = "hwr"
    """The human walking reference: ``"hwr"``, the paper's HWR-LIPM (:mod:`reference`), or
    ``"s2s"``, the follow-up's step-to-step H-LIP (:mod:`s2s`, s2s-reference.md)."""
    initial_step_time_s: float = 0.25
    """``T_s`` before the pilot has finished a step, s (lab 0.25)."""
    min_step_time_s: float = 0.10
    max_step_time_s: float = 1.50
    """Measured single supports are clipped to this range before they become ``T_s``."""
    assumed_dsp_s: float = 0.07
    """``T_DSP`` of ``steplengtheqfinal``, s: the double support of the default pilot."""
    max_step_m: float = 0.5
    """Saturation of ``steplengtheqfinal`` (lab: 0.5 m for Tello)."""
    observer_tau_s: float = 0.005
    """Time constant of the low-pass on the robot disturbance estimate, s; 0 for none."""
    use_disturbance_estimate: bool = True
    """Feed the estimated push on the robot into ``HMIforce``; False makes the estimate zero."""
    disturbance_share: float = 1.0
    """Share of the disturbance term ``(m_H/m_R) F_ext_est`` of ``HMIforce`` (sagittal and
    frontal) sent to the pilot, in [0, 1]. 1 is the paper's law; below 1 the pilot feels less
    of the push than weight scaling gives (an option of issue 15, docs/device-limits.md)."""
    sagittal_haptics: bool = True
    """Send the sagittal bilateral force (``HMIforce`` along x, ``fx_bilateral``) to the pilot;
    False makes it zero. The lab's trials with the S2S reference ran with it off
    (s2s-reference.md section 4: frontal haptics only)."""
    virtual_spring: bool = True
    """Send the virtual spring (``virtualspringeq``, ``fx_spring``) to the pilot; False makes it
    zero (off in the lab's S2S trials). The frontal force ``fy_bilateral`` has no switch here
    (``--no-haptics`` turns all of them off)."""
    passivity_bound_j: float | None = None
    """Energy bound on the bilateral haptic channel, J, each axis (``passivity_limit``,
    Hannaford & Ryu 2002); None (the paper) applies no bound. docs/device-limits.md."""
    max_com_offset_m: float = 1.0
    max_com_speed_mps: float = 3.0
    max_foot_height_m: float = 0.5
    max_foot_force_share: float = 4.0
    """Validation envelope of the measurement: offsets from the interface origin, speeds,
    foot heights, and plate forces as a share of the pilot's weight."""

    @property
    def surrogate_own(self) -> bool:
        """True when neither surrogate key is set: the reference's own pair is used."""
        return self.dcm_surrogate_form == "auto" and self.dcm_surrogate_gain is None

    @property
    def surrogate_form(self) -> str:
        """The DCM surrogate used, ``"paper"`` or ``"blend"``. The pair resolves together: with
        neither key set, the reference's own (``references.SURROGATE_DEFAULTS``); with one set,
        the other keeps the paper's (``"paper"``, ``K_xi = 1``), as before the per-reference
        defaults, so no pair arises that neither the paper nor a reference uses by default."""
        if self.surrogate_own:
            return SURROGATE_DEFAULTS[self.reference][0]
        return "paper" if self.dcm_surrogate_form == "auto" else self.dcm_surrogate_form

    @property
    def surrogate_gain(self) -> float:
        """The ``K_xi`` used (resolved with the form: :attr:`surrogate_form`)."""
        if self.surrogate_own:
            return SURROGATE_DEFAULTS[self.reference][1]
        return 1.0 if self.dcm_surrogate_gain is None else self.dcm_surrogate_gain

    def for_robot(self, model: ReducedModel) -> ControllerParams:
        """These parameters with the robot's reduced model (``Plant.reduced_model``): the
        body of the laws and the step saturation come from the robot, nothing else changes."""
        return replace(self, robot=model.body, max_step_m=model.max_step_m)

    def robot_model(self) -> ReducedModel:
        """The reduced model of the robot these parameters were made for."""
        return ReducedModel(self.robot, self.max_step_m)

    def __post_init__(self) -> None:
        for name in (
            "kx_per_weight",
            "ky_per_weight",
            "initial_step_time_s",
            "min_step_time_s",
            "max_step_time_s",
            "max_step_m",
            "max_com_offset_m",
            "max_com_speed_mps",
            "max_foot_height_m",
            "max_foot_force_share",
        ):
            positive(name, getattr(self, name))
        for name in ("dcm_deadband_m", "assumed_dsp_s", "observer_tau_s"):
            nonnegative(name, getattr(self, name))
        if self.dcm_surrogate_gain is not None:
            finite("dcm_surrogate_gain", self.dcm_surrogate_gain)
        if self.reference not in REFERENCES:
            raise ValueError(f"reference must be one of {REFERENCES}, got {self.reference!r}")
        if self.dcm_surrogate_form not in SURROGATES:
            raise ValueError(
                f"dcm_surrogate_form must be one of {SURROGATES}, got {self.dcm_surrogate_form!r}"
            )
        if not 0.0 <= self.disturbance_share <= 1.0:
            raise ValueError(f"disturbance_share must be in [0, 1], got {self.disturbance_share}")
        if self.passivity_bound_j is not None:
            nonnegative("passivity_bound_j", self.passivity_bound_j)

    def as_dict(self) -> dict:
        """Plain JSON types, for logs; the surrogate as used (``"auto"`` and None resolved)."""
        d = to_plain(self)
        d["dcm_surrogate_form"], d["dcm_surrogate_gain"] = self.surrogate_form, self.surrogate_gain
        return d


@dataclass(slots=True)
class ControllerState:
    """Everything the controller remembers between ticks: plain values, readable for logging."""

    started: bool = False
    fault: Fault = Fault.NONE
    # Pilot side.
    pilot_lifted: list[bool] = field(default_factory=lambda: [False, False])
    pilot_support: Support = Support.DOUBLE
    pilot_liftoff_t: float = 0.0
    pilot_mid_x: float = 0.0
    pilot_mid_y: float = 0.0
    step_time_s: float = 0.25
    pilot_steps: int = 0
    # Reference (human units, pilot frame).
    xi_h: float = 0.0
    ref_x: float = 0.0
    ref_v: float = 0.0
    ref_xi: float = 0.0
    ref_xi_plus: float = 0.0
    ref_x_plus: float = 0.0
    ref_step_time: float = 0.25
    ref_since_liftoff_s: float = 0.0
    """Time since the robot's lift-off in single support (the reference's time into its step),
    0 in double support, s."""
    ref_state: Any = None
    """The walking reference's own state (``WalkingReference.initial_state``; None for the
    stateless HWR-LIPM, an ``S2SState`` for the step-to-step reference)."""
    # Robot side (world frame latches).
    robot_support: Support = Support.DOUBLE
    """The support the robot last reported (``RobotState.support``): the frames latch when it
    changes, never when a change is commanded."""
    cmd_support: Support = Support.DOUBLE
    """The phase the controller commands. It leads ``robot_support`` by the robot's latency."""
    robot_prev: RobotState | None = None
    """The robot's previous report: its feet before a lift-off, and its ``t_s``, after which a
    support change seen now happened."""
    landing_x: float = 0.0
    landing_y: float = 0.0
    """The commanded touch-down target, repeated until the robot reports double support."""
    touchdown_cmd_t: float | None = None
    """Robot time of this step's first touch-down command; None before it and in double support."""
    landing_delay_s: float = 0.0
    """From the last touch-down command to the robot's report of that touch-down, s (measured
    on every commanded landing; read only with ``BalanceParams.predict_landing_delay``)."""
    robot_dsp_start_t: float = 0.0
    robot_liftoff_t: float = 0.0
    stance_x: float = 0.0
    robot_mid_y: float = 0.0
    swing_x0: float = 0.0
    step_length: float = 0.0
    robot_steps: int = 0
    pilot_step_pending: bool = False
    """A pilot lift the robot has not answered with a lift of its own yet."""
    lift_wait_t: float | None = None
    """Robot time at which the robot began to wait for the unload of the foot to lift."""
    own_step: bool = False
    """The current robot step is one it took on its own (BalanceParams.own_steps)."""
    swing_y0: float = 0.0
    own_steps: int = 0
    xi_r_x: float = 0.0
    xi_r_y: float = 0.0
    # Forces.
    f_ff: float = 0.0
    f_fb: float = 0.0
    f_y: float = 0.0
    cop_cmd_x: float = 0.0
    cop_cmd_y: float = 0.0
    f_ext_x: float = 0.0
    f_ext_y: float = 0.0
    # Haptic channel energy (passivity_bound_j): injected into the pilot since start, J.
    pc_energy_x: float = 0.0
    pc_energy_y: float = 0.0
    pc_t: float | None = None
    last_robot: RobotState | None = None


class TelelocomotionController:
    """The controller block: ``step(measurement, robot_state) -> (RobotCommand, HapticCommand)``."""

    def __init__(self, params: ControllerParams | None = None) -> None:
        self.params = p = params or ControllerParams()
        h, r = p.human, p.robot
        self._mh, self._wh, self._hh, self._weight_h = (
            h.mass_kg,
            h.omega,
            h.com_height_m,
            h.weight_n,
        )
        self._mr, self._wr, self._hr, self._weight_r = (
            r.mass_kg,
            r.omega,
            r.com_height_m,
            r.weight_n,
        )
        self._kx = p.kx_per_weight * self._weight_r
        self._ky = p.ky_per_weight * self._weight_r
        self._scale = self._hr / self._hh
        # Parameters read every tick, held as plain floats (the records stay the source).
        g = p.gait
        self._min_dsp, self._unload, self._min_phase = g.min_dsp_s, g.robot_unload_n, g.min_phase
        self._db, self._kxi = p.dcm_deadband_m, p.surrogate_gain
        self._t_dsp, self._max_step = p.assumed_dsp_s, p.max_step_m
        self._bal = p.balance if p.balance.enabled else None
        self._half_l, self._half_w = 0.5 * r.foot_length_m, 0.5 * r.foot_width_m
        self._surrogate = dcm_surrogate if p.surrogate_form == "paper" else dcm_surrogate_blend
        self._share = p.disturbance_share
        self._sagittal_haptics = bool(p.sagittal_haptics)
        self._virtual_spring = bool(p.virtual_spring)
        self.reference: WalkingReference = REFERENCE_BLOCKS[p.reference](
            ReferenceSetup(
                self._wh, self._hh, self._hr, p.assumed_dsp_s, p.dcm_deadband_m, p.max_step_m
            )
        )
        """The walking reference block, chosen by name (``ControllerParams.reference``); it
        owns the step placement."""
        self.observer = LipPushObserver(self._mr, self._wr, p.observer_tau_s)
        """The push observer for ``HMIforce``; it inverts the robot's reduced-order LIP."""
        self.reset()

    def reset(self) -> None:
        """Forget everything learnt since start: the state a new controller has.

        The next :meth:`step` latches its frames again from that tick's records. The runners call
        it when a hold (watchdog, pilot off the plates) ends.
        """
        self.state = ControllerState(
            step_time_s=self.params.initial_step_time_s,
            ref_state=self.reference.initial_state(),
        )

    # ------------------------------------------------------------------ validation
    def check_measurement(self, m: InterfaceMeasurement) -> Fault:
        """Classify a measurement: :data:`Fault.NONE` if usable."""
        p = self.params
        try:
            lf, rf = m.left, m.right
            # A sum of finite floats is finite; any NaN or inf (or an overflow) makes it not.
            total = (
                m.t_s + m.com_x_m + m.com_y_m + m.com_vx_mps + m.com_vy_mps + m.cop_x_m
                + m.cop_y_m + lf.x_m + lf.y_m + lf.height_m + lf.force_n + rf.x_m + rf.y_m
                + rf.height_m + rf.force_n
            )  # fmt: skip
            if not math.isfinite(total):
                return Fault.NON_FINITE
        except (TypeError, AttributeError):
            return Fault.MISSING
        lim, vlim = p.max_com_offset_m, p.max_com_speed_mps
        fmax = p.max_foot_force_share * self._weight_h
        fmin = -0.05 * self._weight_h
        if (
            abs(m.com_x_m) > lim
            or abs(m.com_y_m) > lim
            or abs(m.cop_x_m) > lim
            or abs(m.cop_y_m) > lim
            or abs(m.com_vx_mps) > vlim
            or abs(m.com_vy_mps) > vlim
        ):
            return Fault.OUT_OF_RANGE
        for f in (m.left, m.right):
            if (
                not -0.05 <= f.height_m <= p.max_foot_height_m
                or not fmin <= f.force_n <= fmax
                or abs(f.x_m) > lim
                or abs(f.y_m) > lim
            ):
                return Fault.OUT_OF_RANGE
        return Fault.NONE

    @staticmethod
    def _robot_ok(r: RobotState) -> bool:
        try:
            lf, rf = r.left, r.right
            return math.isfinite(
                r.t_s + r.com_x_m + r.com_vx_mps + r.com_y_m + r.com_vy_mps + r.cop_x_m
                + r.cop_y_m + lf.x_m + lf.y_m + lf.z_m + lf.force_n + rf.x_m + rf.y_m + rf.z_m
                + rf.force_n
            )  # fmt: skip
        except (TypeError, AttributeError):
            return False

    # ------------------------------------------------------------------ the tick
    def step(self, m: InterfaceMeasurement, r: RobotState) -> tuple[RobotCommand, HapticCommand]:
        """One control tick. Never raises on bad data: see :class:`Fault`."""
        s = self.state
        fault = self.check_measurement(m)
        if not self._robot_ok(r):
            fault |= Fault.ROBOT_STATE
        else:
            if s.started:
                self._observe_support(r)
            if r.fell:
                fault |= Fault.ROBOT_FELL
        s.fault = fault
        if fault:
            # No estimate across a fault: the observer restarts from the next good tick.
            s.last_robot = r if not fault & Fault.ROBOT_STATE else None
            s.f_ext_x = s.f_ext_y = 0.0
            return self._safe(r), ZERO_HAPTICS
        if not s.started:
            self._start(m, r)
        self._observe_disturbance(r)
        self._pilot_fsm(m)
        return self._control(m, r)

    def _start(self, m: InterfaceMeasurement, r: RobotState) -> None:
        s = self.state
        s.started = True
        s.pilot_mid_x = 0.5 * (m.left.x_m + m.right.x_m)
        s.pilot_mid_y = 0.5 * (m.left.y_m + m.right.y_m)
        s.robot_support = s.cmd_support = r.support
        s.robot_prev = r
        s.stance_x = 0.5 * (r.left.x_m + r.right.x_m)
        s.robot_mid_y = 0.5 * (r.left.y_m + r.right.y_m)
        s.robot_dsp_start_t = r.t_s
        s.pilot_liftoff_t = m.t_s

    def _observe_support(self, r: RobotState) -> None:
        """Latch the robot's frames when its reported support changes (equations.md section 4).

        The controller commands a phase; the robot's lift-off and touch-down happen when the
        robot says so, a tick later on the LIP plant and any number of ticks later (or earlier)
        on a body with legs. A change seen in this report happened during the interval since the
        previous report; its time is taken as that report's ``t_s``, the moment the LIP plant
        switches (it applies a command over the whole following tick).

        - Lift-off (double -> single): the stance frame moves to the reported stance foot, the
          swing starts from where the swing foot stood in the previous report, the reference's
          step clock starts.
        - Touch-down (single -> double): the frontal frame moves to the reported feet's
          midpoint (where the foot landed, not where it was sent), double support starts.
        A change the controller did not command (an early landing, a lift of the robot's own)
        is taken as it is: the commanded phase follows the robot.
        """
        s = self.state
        new, old = r.support, s.robot_support
        prev = s.robot_prev
        t_event = prev.t_s if prev is not None else 0.0
        s.robot_prev = r
        if new is old:
            return
        s.robot_support = new
        stance = new.stance
        if stance is None:  # touch-down
            if s.touchdown_cmd_t is not None:
                s.landing_delay_s = max(0.0, t_event - s.touchdown_cmd_t)
            s.touchdown_cmd_t = None
            s.robot_dsp_start_t = t_event
            s.robot_mid_y = 0.5 * (r.left.y_m + r.right.y_m)
            s.cmd_support = Support.DOUBLE
            s.own_step = False
            return
        # Lift-off (or, on no plant here, a stance switch in the air: a new step all the same).
        s.stance_x = r.foot(stance).x_m
        swing = (prev or r).foot(stance.other)
        s.swing_x0, s.swing_y0 = swing.x_m, swing.y_m
        s.robot_liftoff_t = t_event
        s.touchdown_cmd_t = None
        s.robot_steps += 1
        if s.cmd_support is not new:  # not the lift commanded: the robot's, so not an own step
            s.cmd_support = new
            s.own_step = False
        s.own_steps += s.own_step

    def _observe_disturbance(self, r: RobotState) -> None:
        """The push on the robot, by the observer of :attr:`observer` (it names its model)."""
        s = self.state
        prev = s.last_robot
        s.last_robot = r
        if not self.params.use_disturbance_estimate:
            s.f_ext_x = s.f_ext_y = 0.0
            return
        if prev is None or prev.fell:
            return
        s.f_ext_x, s.f_ext_y = self.observer.update(prev, r, (s.f_ext_x, s.f_ext_y))

    def _pilot_fsm(self, m: InterfaceMeasurement) -> None:
        s, g = self.state, self.params.gait
        w = self._weight_h
        lifted = s.pilot_lifted
        th = g.lift_height_m, g.down_height_m, g.lift_force_share, g.down_force_share
        lifted[0] = foot_lifted(lifted[0], m.left.height_m, m.left.force_n, w, *th)
        lifted[1] = foot_lifted(lifted[1], m.right.height_m, m.right.force_n, w, *th)
        if lifted[0] and lifted[1]:
            return  # both feet off the plates (a hop): keep the last phase
        if lifted[0]:
            new = Support.RIGHT
        elif lifted[1]:
            new = Support.LEFT
        else:
            new = Support.DOUBLE
        old = s.pilot_support
        if new is old:
            return
        if new is not Support.DOUBLE:
            s.pilot_step_pending = True
        if old is Support.DOUBLE:
            s.pilot_liftoff_t = m.t_s
        elif new is Support.DOUBLE:
            p = self.params
            duration = m.t_s - s.pilot_liftoff_t
            s.step_time_s = min(p.max_step_time_s, max(p.min_step_time_s, duration))
            s.pilot_steps += 1
            s.pilot_mid_x = 0.5 * (m.left.x_m + m.right.x_m)
            s.pilot_mid_y = 0.5 * (m.left.y_m + m.right.y_m)
        else:  # stance switched without a double support (a run): treat as lift-off
            s.pilot_liftoff_t = m.t_s
        s.pilot_support = new

    def _control(
        self, m: InterfaceMeasurement, r: RobotState
    ) -> tuple[RobotCommand, HapticCommand]:
        s = self.state
        t = r.t_s
        wh, hh, wr, hr = self._wh, self._hh, self._wr, self._hr
        mh, mr, weight_h, weight_r = self._mh, self._mr, self._weight_h, self._weight_r
        rl, rr = r.left, r.right
        # ---------------- robot gait state machine (equations.md section 4)
        support = s.cmd_support
        bal = self._bal
        shift_to: Side | None = None  # BalanceParams.refused_lift_shift_s
        if (
            support is DOUBLE
            and s.robot_support is DOUBLE
            and t - s.robot_dsp_start_t >= self._min_dsp
        ):
            lift: Side | None = None
            stance = s.pilot_support.stance
            if stance is not None and (bal is None or s.pilot_step_pending):
                # the foot to lift, unloaded by the robot's own contact force
                if r.foot(stance.other).force_n <= self._unload:
                    lift = stance
                elif bal is not None:
                    if s.lift_wait_t is None:
                        s.lift_wait_t = t
                    elif t - s.lift_wait_t >= bal.max_lift_wait_s:
                        lift = stance  # if it can (below)
            if (
                bal is not None
                and bal.refused_lift_shift_s is not None
                and stance is not None
                and s.pilot_step_pending
                and self._frontal_lift_gap(r, stance) > 0.0
                and abs(rl.y_m - rr.y_m) >= REACH_SHARE * bal.max_step_width_m
                and support_exit(
                    dcm(r.com_x_m, r.com_vx_mps, self._wr),
                    min(rl.x_m, rr.x_m) - self._half_l,
                    max(rl.x_m, rr.x_m) + self._half_l,
                )
                != 0.0
            ):
                shift_to = stance  # the refused lift's stance: the frontal CoP shifts below
            if (
                lift is not None
                and bal is not None
                and not (self._can_lift(r, lift) and self._sagittal_reach_ok(r, lift))
            ):
                lift = None  # standing on that foot would put the DCM past the step's reach
            if lift is None and bal is not None and bal.own_steps:
                lift = self._own_step_stance(r)
                s.own_step = lift is not None
            if lift is not None:
                shift_to = None
                # Command the lift. This tick's laws already run in the new stance frame, taken
                # from the feet the robot reports now; the frames latch again, with the lift-off
                # time, when the robot reports the lift (_observe_support).
                left = lift is Side.LEFT
                support = s.cmd_support = Support.LEFT if left else Support.RIGHT
                s.stance_x = (rl if left else rr).x_m
                s.swing_x0 = (rr if left else rl).x_m
                s.swing_y0 = (rr if left else rl).y_m
                s.robot_liftoff_t = t
                s.pilot_step_pending = False
                s.lift_wait_t = None
        # ---------------- reference (human units, pilot frame)
        x_h = m.com_x_m - s.pilot_mid_x
        xi_h = self._surrogate(dcm(x_h, m.com_vx_mps, wh), x_h, self._db, self._kxi)
        in_ssp = support is not DOUBLE
        # The reference block: the paper's HWR-LIPM or the follow-up's step-to-step H-LIP.
        ref_x, ref_v, ref_xi, x_plus, xi_plus, t_eff, phase_t = self.reference.update(
            s.ref_state, t, in_ssp, s.robot_liftoff_t, s.robot_dsp_start_t, xi_h, s.step_time_s
        )
        # ---------------- sagittal DBFT (robotfeedforward, robotfeedback)
        stance_x = s.stance_x
        vx_r = r.com_vx_mps
        x_r = r.com_x_m - stance_x
        xi_r = dcm(x_r, vx_r, wr)
        f_ff = (
            robot_feedforward(contact_force(mh, wh, ref_x, 0.0), weight_r, weight_h)
            if in_ssp
            else 0.0
        )
        f_fb = robot_feedback(ref_xi, hh, xi_r, hr, self._kx)
        cop_x = cop_for_force(x_r, f_ff + f_fb, mr, wr) + stance_x
        # ---------------- frontal DBFT (equations.md section 3)
        mid_y = s.robot_mid_y
        y_r = r.com_y_m - mid_y
        xi_yr = dcm(y_r, r.com_vy_mps, wr)
        f_yh = contact_force(mh, wh, m.com_y_m, m.cop_y_m)
        xi_yh = dcm(m.com_y_m - s.pilot_mid_y, m.com_vy_mps, wh)
        f_y = frontal_robot_force(f_yh, xi_yh, hh, xi_yr, hr, self._ky, weight_r, weight_h)
        cop_y = cop_for_force(y_r, f_y, mr, wr) + mid_y
        if bal is not None and bal.capture_margin_m >= 0.0:
            hw = self._half_w
            if support is DOUBLE:
                lo, hi = min(rl.y_m, rr.y_m) - hw, max(rl.y_m, rr.y_m) + hw
            elif support is Support.LEFT:  # only the stance foot's outer edge: the swing
                lo, hi = -math.inf, rl.y_m + hw  # foot, landing inside, covers the inner one
            else:
                lo, hi = rr.y_m - hw, math.inf
            cop_y = guarded_cop(cop_y, xi_yr + mid_y, lo, hi, bal.capture_margin_m)
        if shift_to is not None:
            cop_y = self._shift_cop(r, shift_to, cop_y)
        if (
            bal is not None
            and bal.plan_lift_cop
            and support is DOUBLE
            and s.robot_support is DOUBLE
        ):
            cop_x, cop_y = self._plan_cop(r, cop_x, cop_y)
        # ---------------- step placement and swing foot (steplengtheqfinal, section 5)
        swing_x = swing_y = swing_z = 0.0
        if in_ssp:
            left = support is Support.LEFT
            ell = self.reference.step_length(xi_r, xi_plus, vx_r)
            s.step_length = ell
            robot_stance_y = (rl if left else rr).y_m
            target = stance_x + ell
            if s.own_step:  # a step of the robot's own: its own timing and height
                duration = bal.own_step_time_s  # type: ignore[union-attr]
                swing_y = s.swing_y0
                swing_z = bal.own_step_height_m * math.sin(math.pi * min(1.0, phase_t / duration))  # type: ignore[union-attr]
                touch_down = phase_t >= duration
            else:
                pilot_swing, pilot_stance = (m.right, m.left) if left else (m.left, m.right)
                # The robot's swing foot keeps the pilot's lateral placement relative to the
                # stance foot, scaled by h_R/h_H (equations.md section 5); the stance foot
                # anchors it.
                swing_y = robot_stance_y + (pilot_swing.y_m - pilot_stance.y_m) * self._scale
                swing_z = pilot_swing.height_m * self._scale
                duration = t_eff
                pilot_down = not s.pilot_lifted[1 if left else 0]
                touch_down = pilot_down and phase_t >= self._min_phase * t_eff
                if bal is not None and bal.max_ssp_s is not None:
                    duration = min(t_eff, bal.max_ssp_s)
                    touch_down = touch_down or phase_t >= bal.max_ssp_s
            if bal is not None:
                xi_y = dcm(r.com_y_m, r.com_vy_mps, wr)
                side = -1.0 if left else 1.0  # where the swing foot lands: right of a left stance
                if bal.capture_margin_m >= 0.0:
                    horizon = max(0.0, duration - phase_t)
                    if bal.predict_landing_delay:
                        horizon += s.landing_delay_s
                    swing_y = self._capture_y(r, xi_y, swing_y, robot_stance_y, side, horizon)
                if bal.own_steps and phase_t >= 0.25 * bal.own_step_time_s:
                    reach = side * (xi_y - robot_stance_y)
                    if reach < -self._half_w:
                        # The DCM has passed the stance foot's outer edge: no step of this
                        # foot can catch it. Land now; the other foot then steps on its own.
                        touch_down = True
                    elif (
                        reach - self._half_w + bal.capture_margin_m
                        >= REACH_SHARE * bal.max_step_width_m
                        or abs(xi_r) >= REACH_SHARE * self._max_step
                    ):
                        # Waiting longer for the pilot's foot would put the DCM past what
                        # this step can reach (sideways, or the step law's saturation): land
                        # now, at the edge of reach, and catch the rest in double support.
                        touch_down = True
            if touch_down:
                # Command the touch-down on the law's target; it is repeated until the robot
                # reports double support, and the frames latch then (_observe_support).
                support = s.cmd_support = DOUBLE
                swing_x, swing_z = target, 0.0
                s.landing_x, s.landing_y = target, swing_y
                s.own_step = False
                if s.touchdown_cmd_t is None:
                    s.touchdown_cmd_t = t
            else:
                swing_x = swing_blend(s.swing_x0, target, phase_t / duration)
        elif s.robot_support is not DOUBLE:  # a touch-down commanded, not yet reported
            if (
                bal is not None
                and bal.predict_landing_delay
                and bal.capture_margin_m >= 0.0
                and s.touchdown_cmd_t is not None
            ):
                # Aim again at the DCM predicted for the rest of the measured landing delay.
                left = s.robot_support is Support.LEFT
                rest = max(0.0, s.landing_delay_s - (t - s.touchdown_cmd_t))
                s.landing_y = self._capture_y(
                    r, dcm(r.com_y_m, r.com_vy_mps, wr), s.landing_y, (rl if left else rr).y_m,
                    -1.0 if left else 1.0, rest,
                )  # fmt: skip
            swing_x, swing_y = s.landing_x, s.landing_y
        # ---------------- haptics (HMIforce, virtualspringeq, frontal)
        share = self._share
        fx_b = (
            hmi_force(vx_r, hr, wr, ref_v, hh, wh, weight_h, weight_r, share * s.f_ext_x)
            if self._sagittal_haptics
            else 0.0
        )
        fy_b = hmi_force(
            r.com_vy_mps, hr, wr, m.com_vy_mps, hh, wh, weight_h, weight_r, share * s.f_ext_y
        )
        f_s = virtual_spring(mh, wh, x_plus) if self._virtual_spring else 0.0
        bound = self.params.passivity_bound_j
        if bound is not None:
            # passivity observer/controller on each bilateral axis (the spring is left alone)
            dt = 0.0 if s.pc_t is None else max(0.0, t - s.pc_t)
            s.pc_t = t
            fx_b, s.pc_energy_x = passivity_limit(fx_b, m.com_vx_mps, s.pc_energy_x, bound, dt)
            fy_b, s.pc_energy_y = passivity_limit(fy_b, m.com_vy_mps, s.pc_energy_y, bound, dt)
        # ---------------- telemetry
        s.xi_h, s.ref_x, s.ref_v, s.ref_xi = xi_h, ref_x, ref_v, ref_xi
        s.ref_xi_plus, s.ref_x_plus, s.ref_step_time, s.ref_since_liftoff_s = (
            xi_plus,
            x_plus,
            t_eff,
            phase_t,
        )
        s.xi_r_x, s.xi_r_y = xi_r, xi_yr
        s.f_ff, s.f_fb, s.f_y, s.cop_cmd_x, s.cop_cmd_y = f_ff, f_fb, f_y, cop_x, cop_y
        return (
            RobotCommand(cop_x, cop_y, support, swing_x, swing_y, swing_z),
            HapticCommand(fx_b, f_s, fy_b),
        )

    def _capture_y(
        self, r: RobotState, xi_y: float, copy_y: float, stance_y: float, side: float,
        horizon_s: float,
    ) -> float:  # fmt: skip
        """The lateral capture placement (BalanceParams.capture_margin_m): ``copy_y`` moved out
        as far as the frontal DCM ``xi_y`` predicted ``horizon_s`` ahead under the applied CoP
        needs (:func:`predicted_dcm`, :func:`lateral_step_target`), world frame, m."""
        bal = self._bal
        assert bal is not None
        xi_td = predicted_dcm(xi_y, r.cop_y_m, self._wr, horizon_s)
        return lateral_step_target(
            copy_y, stance_y, xi_td, side, self._half_w,
            bal.capture_margin_m, bal.min_foot_gap_m, bal.max_step_width_m,
        )  # fmt: skip

    def _can_lift(self, r: RobotState, stance: Side) -> bool:
        """Whether the robot may stand on ``stance`` and lift the other foot (BalanceParams):
        only if the swing foot could then catch the frontal DCM.

        Once lifted, the DCM runs from the stance foot as ``d e^{omega t}``
        (:func:`~telelocomotion.laws.step_placement.predicted_dcm`), with ``d`` its distance from
        the stance foot toward the swing side; after the quickest step (``own_step_time_s``) it
        must still lie within :data:`REACH_SHARE` of the widest step. A DCM on the far side of
        the stance foot, or over the foot to be lifted, fails this.
        """
        bal = self._bal
        assert bal is not None
        foot, swing = r.foot(stance), r.foot(stance.other)
        side = 1.0 if swing.y_m > foot.y_m else -1.0
        d = side * (dcm(r.com_y_m, r.com_vy_mps, self._wr) - foot.y_m)
        if d < -self._half_w:
            return False
        reach = predicted_dcm(d, 0.0, self._wr, bal.own_step_time_s)
        return reach - self._half_w + bal.capture_margin_m <= REACH_SHARE * bal.max_step_width_m

    def _frontal_lift_gap(self, r: RobotState, stance: Side) -> float:
        """How far, m, the frontal DCM lies beyond the point where :meth:`_can_lift` would
        admit a lift onto ``stance``, toward the foot to be lifted (BalanceParams): positive
        only where the lift is refused because the DCM is too far from the stance foot on the
        swing side, the case that moving the DCM toward the stance foot cures; 0 or less where
        the lift is admissible or the DCM is on the far side of the stance foot."""
        bal = self._bal
        assert bal is not None
        foot, swing = r.foot(stance), r.foot(stance.other)
        side = 1.0 if swing.y_m > foot.y_m else -1.0
        d = side * (dcm(r.com_y_m, r.com_vy_mps, self._wr) - foot.y_m)
        if d < -self._half_w:
            return 0.0
        return d - self._frontal_admissible_m()

    def _frontal_admissible_m(self) -> float:
        """The farthest the frontal DCM may lie from the stance foot, toward the foot to be
        lifted, for :meth:`_can_lift` to admit the lift, m: ``(REACH_SHARE max_step_width_m +
        w_f/2 - capture_margin_m) e^{-omega own_step_time_s}`` (its condition solved for ``d``;
        at least ``-w_f/2``, where :meth:`_can_lift` stops admitting in any case)."""
        bal = self._bal
        assert bal is not None
        admissible = REACH_SHARE * bal.max_step_width_m + self._half_w - bal.capture_margin_m
        return admissible * math.exp(-self._wr * bal.own_step_time_s)

    def _shift_cop(self, r: RobotState, stance: Side, cop_y: float) -> float:
        """BalanceParams.refused_lift_shift_s: the frontal CoP (world frame, m) that brings the
        DCM over the ``stance`` foot in ``refused_lift_shift_s``, ``p = (xi* - xi e^{omega T}) /
        (1 - e^{omega T})`` from ``predicted_dcm(xi, p, omega, T) = xi*`` (eq. ``LIPeqmain``), or
        ``cop_y`` where that already moves it further toward the lifted foot; never past the
        lifted foot's outer edge. The lift is admissible (:meth:`_frontal_lift_gap` at 0) before
        the DCM gets over the stance foot, so recomputing this every tick still reaches it (a
        CoP aimed at the admissible point itself would approach it only asymptotically)."""
        bal = self._bal
        assert bal is not None and bal.refused_lift_shift_s is not None
        foot, lifted = r.foot(stance), r.foot(stance.other)
        side = 1.0 if lifted.y_m > foot.y_m else -1.0
        xi = dcm(r.com_y_m, r.com_vy_mps, self._wr)
        target = foot.y_m  # over the stance foot: the lift is admissible before it gets there
        e = math.exp(self._wr * bal.refused_lift_shift_s)
        p = (target - xi * e) / (1.0 - e)
        edge = lifted.y_m + side * self._half_w
        p = side * min(side * p, side * edge)
        return p if side * p > side * cop_y else cop_y

    def _plan_cop(self, r: RobotState, cop_x: float, cop_y: float) -> tuple[float, float]:
        """BalanceParams.plan_lift_cop: the double-support CoP command (world frame, m) on the
        hull of the reported feet; while a pilot lift is pending and the robot's is refused,
        the hull's CoP that makes it admissible soonest (:func:`laws.support.lift_cop`)."""
        bal, s = self._bal, self.state
        assert bal is not None
        hl, hw, w = self._half_l, self._half_w, self._wr
        rl, rr = r.left, r.right
        poly = support_polygon(((rl.x_m, rl.y_m), (rr.x_m, rr.y_m)), hl, hw)
        xs, ys = [v[0] for v in poly], [v[1] for v in poly]
        cx = min(max(cop_x, min(xs)), max(xs))
        cy = min(max(cop_y, min(ys)), max(ys))
        stance = s.pilot_support.stance
        if (
            stance is not None
            and s.pilot_step_pending
            and not (self._can_lift(r, stance) and self._sagittal_reach_ok(r, stance))
        ):
            foot, lifted = r.foot(stance), r.foot(stance.other)
            side = 1.0 if lifted.y_m > foot.y_m else -1.0
            d_y = max(-hw, REACH_SHARE * self._frontal_admissible_m())
            d_x = REACH_SHARE * self._max_step * math.exp(-w * bal.own_step_time_s)
            y0, y1 = foot.y_m, foot.y_m + side * d_y
            plan = lift_cop(
                poly, dcm(r.com_x_m, r.com_vx_mps, w), dcm(r.com_y_m, r.com_vy_mps, w),
                (foot.x_m - d_x, foot.x_m + d_x), (min(y0, y1), max(y0, y1)), w, cx, cy,
                PLAN_DT_S, PLAN_HORIZON_S,
            )  # fmt: skip
            if plan is not None:
                return plan[0]
        return project(poly, cx, cy)

    def _sagittal_reach_ok(self, r: RobotState, stance: Side) -> bool:
        """Whether a step on ``stance`` can still catch the sagittal DCM (BalanceParams).

        The DCM, ``d`` ahead of (or behind) the stance foot, runs as ``d e^{omega t}``; after the
        quickest step it must be within :data:`REACH_SHARE` of ``max_step_m``, the saturation of
        ``steplengtheqfinal``. Standing on the rear foot while the DCM is far ahead (or on the
        front foot while it is far behind) fails this: the robot would fall at lift-off.
        """
        bal = self._bal
        assert bal is not None
        d = dcm(r.com_x_m, r.com_vx_mps, self._wr) - r.foot(stance).x_m
        return abs(predicted_dcm(d, 0.0, self._wr, bal.own_step_time_s)) <= (
            REACH_SHARE * self._max_step
        )

    def _own_step_stance(self, r: RobotState) -> Side | None:
        """The stance of a step the robot must take on its own, or None (BalanceParams).

        In double support the CoP can hold the DCM only while the DCM is inside the support
        (:func:`~telelocomotion.laws.step_placement.support_exit`). Once it leaves sideways, the
        foot on that side steps out (the lateral capture placement sets how far); once it leaves
        forward or backward by more than :data:`OWN_STEP_EXIT_X_M`, the trailing foot steps.
        """
        w = self._wr
        xi_x = dcm(r.com_x_m, r.com_vx_mps, w)
        xi_y = dcm(r.com_y_m, r.com_vy_mps, w)
        lf, rf = r.left, r.right
        hw, hl = self._half_w, self._half_l
        ey = support_exit(xi_y, min(lf.y_m, rf.y_m) - hw, max(lf.y_m, rf.y_m) + hw)
        if ey != 0.0:  # the foot on the side the DCM leaves by steps: stand on the other
            return Side.RIGHT if (ey > 0.0) == (lf.y_m >= rf.y_m) else Side.LEFT
        ex = support_exit(xi_x, min(lf.x_m, rf.x_m) - hl, max(lf.x_m, rf.x_m) + hl)
        if abs(ex) > OWN_STEP_EXIT_X_M:  # the trailing foot steps: stand on the leading one
            if lf.x_m == rf.x_m:  # side by side: stand on the foot nearer the lateral DCM
                return Side.LEFT if abs(xi_y - lf.y_m) <= abs(xi_y - rf.y_m) else Side.RIGHT
            return Side.LEFT if (ex > 0.0) == (lf.x_m > rf.x_m) else Side.RIGHT
        return None

    # ------------------------------------------------------------------ safe reaction
    def _safe(self, r: RobotState) -> RobotCommand:
        """Zero haptics (by the caller); the robot to :func:`safe_robot_command`."""
        s = self.state
        s.f_ff = s.f_fb = s.f_y = 0.0
        s.cmd_support = Support.DOUBLE
        s.own_step = False
        if not self._robot_ok(r):
            # Nothing sensible to command: hold double support at the last good CoP.
            return RobotCommand(s.cop_cmd_x, s.cop_cmd_y, Support.DOUBLE)
        cmd = safe_robot_command(r, self.params)
        s.cop_cmd_x, s.cop_cmd_y = cmd.cop_x_m, cmd.cop_y_m
        # In single support the swing foot is being put down: the frames latch when the robot
        # reports it (_observe_support).
        return cmd


def safe_robot_command(r: RobotState, params: ControllerParams) -> RobotCommand:
    """The robot's safe behaviour, from its own state alone: double support, CoP on its DCM.

    In double support (or fallen): ``RobotCommand(xi_x, xi_y, DOUBLE)`` with
    ``xi = x + v / omega_R``, the capture point; the robot saturates the CoP to its support. In
    single support the swing foot is put down now, at the stance foot plus the step that captures
    the robot with a standing reference (``steplengtheqfinal``, saturated to ``max_step_m``), at
    its current width. The controller's fault path and the runtime's hold both use it.
    """
    w = params.robot.omega
    xi_x = dcm(r.com_x_m, r.com_vx_mps, w)
    xi_y = dcm(r.com_y_m, r.com_vy_mps, w)
    if not (math.isfinite(xi_x) and math.isfinite(xi_y)):
        return RobotCommand(r.cop_x_m, r.cop_y_m, Support.DOUBLE)
    stance = r.support.stance
    if stance is None or r.fell:
        return RobotCommand(xi_x, xi_y, Support.DOUBLE)
    foot, swing = r.foot(stance), r.foot(stance.other)
    ell = step_length_closed_loop(
        xi_x - foot.x_m,
        0.0,
        params.robot.com_height_m,
        params.human.com_height_m,
        r.com_vx_mps,
        params.assumed_dsp_s,
        params.max_step_m,
    )
    return RobotCommand(xi_x, xi_y, Support.DOUBLE, foot.x_m + ell, swing.y_m, 0.0)
