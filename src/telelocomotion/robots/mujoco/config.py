"""Choosing the full-body robot by name (``--robot mujoco``), and the controller parameters
that suit it.

The controller's code does not change for the full body. The robot owns its reduced model
(``MujocoRobot.reduced_model``: Table I's mass and CoM height, which the model is built to,
and the line feet's real width, none), and the controller is built from it as from the LIP
plant's. :data:`FULL_BODY_CONTROLLER` lists the few controller defaults that differ for the
full body, with why; a user's ``[controller]`` table still overrides each of them.
:data:`FULL_BODY_ROBOT` likewise lists the robot settings ``--robot mujoco`` runs with that
are not the robot class's own defaults (its whole-body controller), under the ``[robot]`` table.
"""

from __future__ import annotations

import copy
from typing import Any

__all__ = [
    "FULL_BODY_CONTROLLER",
    "FULL_BODY_ROBOT",
    "ROBOTS",
    "full_body_config",
    "make_robot",
    "robot_params",
]

ROBOTS = ("lip", "mujoco")
"""The robots ``--robot`` chooses from: the paper's reduced-order plant, or the full body."""

FULL_BODY_CONTROLLER: dict[str, Any] = {
    "observer_tau_s": 0.1,
    "balance": {
        "capture_margin_m": 0.03,
        "refused_lift_shift_s": 0.1,
        "max_lift_wait_s": 0.03,
        "plan_lift_cop": True,
        "predict_landing_delay": True,
    },
    # "capture_margin_m" (round nine; 4 cm from round one to eight, the LIP's 2 cm): the
    # lateral capture placement aims the predicted frontal DCM 3 cm inside the double support.
    # The margin enters every frontal rule (the placement, the lift check, the early landing,
    # the guarded CoP): a wider margin lands the feet wider, and a DCM further inside the new
    # stance foot then runs further during its single support, so the lifts the frontal check
    # refuses, and the robot's steps out of phase with its pilot, grow with it. With round
    # nine's observer, walk runs that ended fallen over seeds 0-39: 2 cm 7/20 (seeds 0-19
    # only), 2.5 cm 3/40, 3 cm 1/40, 3.5 cm 4/40, 4 cm 8/40, 5 cm 20/20. Stepping in place
    # and the push stay at 0/20 with 3 cm. The sideways push pays for it: 11/20 with 3 cm
    # against 0/20 with 4 cm (the DCM outruns the widest step; docs/reproduction.md,
    # "Round nine"); a user who needs it sets [controller.balance] capture_margin_m = 0.04.
    # "refused_lift_shift_s" (issue 9, round seven): a lift refused after a wide step, with the
    # sagittal DCM already past the feet, shifts the frontal CoP so that the lift becomes
    # admissible within 0.1 s, instead of the robot waiting in double support while its
    # sagittal DCM runs off. Over 20 seeds against round six's default: walk 9/20 falls
    # against 11/20 (1.01 m against 0.91 m), push 0/20 and sideways push 1/20 as before,
    # stepping in place 0/20 (docs/reproduction.md, "Round seven").
    # "max_lift_wait_s" (issue 9, round eight): the full body unloads a foot itself once its
    # lift is commanded (its load ramped out over ``[robot.wbc] load_ramp_s``, 20 ms), so the
    # controller waits at most 30 ms for the lever-rule unload, not the LIP's 150 ms; each
    # wait left the sagittal DCM running ahead in double support. "plan_lift_cop" (round
    # eight): the double-support CoP on the feet's hull, and a refused lift made admissible on
    # both axes at once. Measurements in docs/reproduction.md, "Round eight".
    # "observer_tau_s" (round nine): the push observer inverts the robot's LIP
    # (control/observers.py). On the LIP plant it is exact; on the full body its model error
    # (height variation, angular momentum, impacts) is a "push" of 7.6 N RMS with the LIP's
    # 5 ms low-pass, which HMIforce multiplies by m_H/m_R = 3.7 and feeds to the pilot. A
    # 0.1 s low-pass (cut-off 1.6 Hz, under the 3 Hz stepping) leaves the 30 N x 0.3 s push
    # felt (peak torso force 147 N against 149 N) and takes the walk's standing runs from
    # 0.51 to 1.25 m (7 of 17 short of 1.0 m) to 1.15 to 1.31 m (none short), and the
    # sideways push from 4/20 falls to 0/20, both with the 4 cm margin of the time
    # (docs/reproduction.md, "Round nine"; tests/test_mujoco_robot.py holds the push kept
    # and the model error cut to under a third).
    # "predict_landing_delay" (round nine): the lateral capture placement aims at the frontal
    # DCM predicted for when the robot reports the touch-down, 20 to 70 ms after the command
    # on the full body, measured on each landing. With it, against without (20 seeds, runs
    # that ended fallen): the walk 0/20 either way (seeds 0-39: 1/40 either way), the push
    # and stepping in place 0/20, the sideways push 7/20 against 11/20, and the walk of 20
    # sampled pilots 9/20 against 16/20 (one of whose landings, without it, left the DCM
    # 3.4 cm outside the foot that landed). Its neighbourhood is steep: with a 3.5 cm margin
    # the walk falls 14/20 (the robot outruns its reference).
}


FULL_BODY_ROBOT: dict[str, Any] = {
    "wbc": {
        "controller": "tsid",
        "landing_hover_m": 0.0,
        "tsid": {"cop_weight_x": 100.0, "cop_weight_y": 100.0},
    },
    # The whole-body controller ``--robot mujoco`` runs (issue 9, round six): the task-space
    # inverse dynamics with the landing that descends while it travels (round five) and the
    # ground force held at the commanded CoP on both axes (round six). Over 20 seeds, runs
    # that ended fallen against the force QP's (the class default, ``MujocoRobotParams()``):
    # step-in-place 0/20 against 0/20, walk 11/20 against 20/20, push 0/20 against 10/20,
    # sideways push 1/20 against 6/20 (docs/reproduction.md, "Round six"). A user's
    # ``[robot]`` table still overrides each of these; one that sets ``[robot.wbc] controller
    # = "force"`` gets the class default's whole-body settings (round five's force QP,
    # hovering landing) with its own overrides, none of these.
}


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def full_body_config(config: dict[str, Any]) -> dict[str, Any]:
    """``config`` with :data:`FULL_BODY_CONTROLLER` under its ``[controller]`` table."""
    out = dict(config)
    out["controller"] = _merge(FULL_BODY_CONTROLLER, config.get("controller", {}))
    return out


def robot_params(overrides: dict[str, Any]):
    """:class:`MujocoRobotParams` with :data:`FULL_BODY_ROBOT` and then the ``[robot]`` table
    applied (``ConfigError`` if bad); with ``[robot.wbc] controller = "force"`` the table is
    applied to the class default alone."""
    from telelocomotion.config import apply_overrides
    from telelocomotion.robots.mujoco.robot import MujocoRobotParams

    if not isinstance(overrides, dict):
        return apply_overrides(MujocoRobotParams(), overrides, "robot")  # its own error
    wbc = overrides.get("wbc")
    if isinstance(wbc, dict) and wbc.get("controller") == "force":
        return apply_overrides(MujocoRobotParams(), overrides, "robot")  # the class default
    return apply_overrides(MujocoRobotParams(), _merge(FULL_BODY_ROBOT, overrides), "robot")


def make_robot(params, **kwargs):
    """The full-body robot block (needs the ``[mujoco]`` extra)."""
    from telelocomotion.robots.mujoco.robot import MujocoRobot

    return MujocoRobot(params, **kwargs)
