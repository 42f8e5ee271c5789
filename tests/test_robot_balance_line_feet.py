"""The refused-lift shift for robots whose feet have no width (BalanceParams.refused_lift_shift_s,
issue 9, round seven; docs/reproduction.md, "Round seven")."""

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from telelocomotion.control.controller import (
    BalanceParams,
    ControllerParams,
    TelelocomotionController,
)
from telelocomotion.laws.lipm import exact_tick
from telelocomotion.ports import FootState, RobotState, Side, Support

LINE_FEET = {"robot": {"body": {"foot_width_m": 0.002}},
             "controller": {"balance": {"capture_margin_m": 0.04}}}  # fmt: skip
"""The LIP plant with the full body's line feet and capture margin, its double support the box
(the paper's ``U``; ``examples/lip-line-feet.toml`` now also sets the hull and the rule)."""


SHIFT_S = 0.1


def _line_feet(shift: bool) -> dict:
    bal = {"capture_margin_m": 0.04} | ({"refused_lift_shift_s": SHIFT_S} if shift else {})
    return {"robot": {"body": {"foot_width_m": 0.002}}, "controller": {"balance": bal}}


def test_the_shift_is_off_by_default_and_validated():
    assert BalanceParams().refused_lift_shift_s is None
    for bad in (0.0, -0.1, math.nan):
        with pytest.raises(ValueError, match="refused_lift_shift_s"):
            BalanceParams(refused_lift_shift_s=bad)


@pytest.mark.parametrize("seed", [10])
def test_a_line_foot_walk_that_fell_stands_with_the_shift(tmp_path, seed):
    """Seed 10 of the line-foot LIP walk falls with the lift refused after a wide step (the
    robot waits in double support while its sagittal DCM runs off); with the shift it does not."""
    from telelocomotion.experiments.run import run_experiment

    off = run_experiment("walk", tmp_path / "off", seed=seed, config=_line_feet(False),
                         figures=False).metrics  # fmt: skip
    on = run_experiment("walk", tmp_path / "on", seed=seed, config=_line_feet(True),
                        figures=False).metrics  # fmt: skip
    assert off["fell"] and not off["pilot_fell"]
    assert not on["fell"]


def _controller() -> TelelocomotionController:
    robot = dataclasses.replace(ControllerParams().robot, foot_width_m=0.002)
    bal = BalanceParams(capture_margin_m=0.04, refused_lift_shift_s=SHIFT_S)
    return TelelocomotionController(ControllerParams(robot=robot, balance=bal))


def _state(y: float, vy: float, width: float) -> RobotState:
    left, right = FootState(0.0, 0.5 * width, 0.0, 150.0), FootState(0.0, -0.5 * width, 0.0, 150.0)
    return RobotState(0.0, 0.0, 0.0, y, vy, left, right, Support.DOUBLE, 0.0, y)


@settings(max_examples=60, derandomize=True)
@given(width=st.floats(0.08, 0.25), share=st.floats(0.0, 1.0), vy=st.floats(-0.2, 0.2))
def test_the_shift_makes_a_refused_lift_admissible(width, share, vy):
    """The admissibility property: standing on both feet with the frontal DCM between them
    where ``_can_lift`` refuses the left stance, the LIP under the shift's CoP (recomputed each
    tick, as the controller does) carries its DCM toward the left foot monotonically, never
    past it, and the lift is admitted in at most ``refused_lift_shift_s`` (the CoP aims the DCM
    over the stance foot in that time; the admissible point lies before it, eq. ``LIPeqmain``),
    or, where that CoP would lie past the lifted foot's edge, within the edge CoP's time to
    the admissible point and ``refused_lift_shift_s`` more."""
    c = _controller()
    w, hw = c._wr, c._half_w
    y = -0.5 * width + share * width
    x, v = y - vy / w, vy  # a DCM at y, the CoM moving at vy
    if c._frontal_lift_gap(_state(x, v, width), Side.LEFT) <= 0.0:
        assert c._can_lift(_state(x, v, width), Side.LEFT)
        return
    assert not c._can_lift(_state(x, v, width), Side.LEFT)
    dt, t, xi_prev, clipped = 0.001, 0.0, y, False
    while not c._can_lift(r := _state(x, v, width), Side.LEFT):
        p = c._shift_cop(r, Side.LEFT, 0.0)
        assert -0.5 * width - hw - 1e-12 <= p  # never past the lifted foot's outer edge
        clipped |= p <= -0.5 * width - hw + 1e-12
        x, v = exact_tick(x, v, w, dt, p)
        t += dt
        xi = x + v / w
        assert xi_prev < xi <= 0.5 * width  # toward the left foot, not past it
        xi_prev = xi
        assert t < 3.0
    if not clipped:  # the CoP aimed the DCM over the stance foot in SHIFT_S: admitted before
        assert t <= SHIFT_S + dt
    else:  # saturated at the edge first: at most the edge's time to the admissible point
        # xi* = 0.5 width - (0.8 max_step_width + hw - margin) e^{-omega T}, then SHIFT_S
        edge = -0.5 * width - hw
        xi_star = 0.5 * width - (0.8 * 0.25 + hw - 0.04) * math.exp(-w * 0.2)
        t_edge = math.log((xi_star - edge) / (y - edge)) / w
        assert t <= t_edge + SHIFT_S + dt


def test_the_shift_moves_the_cop_only_toward_the_lifted_foot():
    """Where the frontal law's CoP already moves the DCM faster toward the stance foot, the
    shift keeps it; where the DCM is admissible or past the stance foot, there is no gap."""
    c = _controller()
    r = _state(-0.06, 0.0, 0.24)  # DCM 0.18 m from the left foot: refused
    assert c._frontal_lift_gap(r, Side.LEFT) > 0.0
    p = c._shift_cop(r, Side.LEFT, 0.0)
    assert -0.121 <= p < -0.06
    assert c._shift_cop(r, Side.LEFT, -0.2) == -0.2
    assert c._frontal_lift_gap(_state(0.10, 0.0, 0.24), Side.LEFT) <= 0.0
    assert c._frontal_lift_gap(_state(0.20, 0.0, 0.24), Side.LEFT) == 0.0  # past the left foot


def test_the_full_body_runs_with_the_shift_and_the_lip_without():
    """``--robot mujoco`` gets ``refused_lift_shift_s`` from FULL_BODY_CONTROLLER; the LIP's
    defaults (``telelocomotion run all``) keep it off."""
    pytest.importorskip("mujoco")
    from telelocomotion.experiments.run import validate_config

    _, lip, _ = validate_config("walk", {}, "lip")
    _, body, _ = validate_config("walk", {}, "mujoco")
    assert lip.balance.refused_lift_shift_s is None
    assert body.balance.refused_lift_shift_s == pytest.approx(0.1)
    assert body.balance.capture_margin_m == pytest.approx(0.03)
