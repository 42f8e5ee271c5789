"""``BalanceParams.plan_lift_cop`` (issue 9, round eight) and its laws, ``laws.support.lift_cop``
and ``clip_to_box``.

Checked: the lift CoP against an integration of the LIP (``exact_tick``) held at it, its
minimality in time, the clip against sampled points; the controller commanding only CoPs the
feet can realise; a line-foot walk that falls on the hull standing with the rule; the rule off
for the LIP and on for the full body; the batch engine's refusal.
"""

import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from telelocomotion.laws.lipm import dcm, exact_tick
from telelocomotion.laws.support import (
    clip_to_box,
    contains,
    lift_cop,
    project,
    support_polygon,
)
from telelocomotion.ports import Support

SETTINGS = settings(max_examples=200, derandomize=True, deadline=None)
OMEGA = 4.22
coord = st.integers(-300_000, 300_000).map(lambda i: i * 1e-6)
small = st.integers(-150_000, 150_000).map(lambda i: i * 1e-6)


@st.composite
def stance(draw):
    """Two line feet, staggered, 0.04 to 0.3 m apart sideways (a double support)."""
    x = draw(coord)
    dx = draw(small)
    w = draw(st.integers(40_000, 300_000).map(lambda i: i * 1e-6))
    return ((x, w / 2), (x + dx, -w / 2))


@SETTINGS
@given(stance(), coord, coord, coord, coord, coord, coord)
def test_clip_to_box_is_the_polygon_inside_the_box(feet, a, b, c, d, px, py):
    """Every vertex of the clip lies in the polygon and in the box; a sampled point of the
    polygon inside the box lies in the clip; empty only where they do not meet."""
    poly = support_polygon(feet, 0.03, 0.001)
    x0, x1 = sorted((a, b))
    y0, y1 = sorted((c, d))
    clip = clip_to_box(poly, x0, x1, y0, y1)
    for vx, vy in clip:
        assert contains(poly, vx, vy, 1e-9)
        assert x0 - 1e-12 <= vx <= x1 + 1e-12 and y0 - 1e-12 <= vy <= y1 + 1e-12
    q = project(poly, px, py)  # a point of the polygon
    if x0 <= q[0] <= x1 and y0 <= q[1] <= y1:
        assert clip and contains(clip, q[0], q[1], 1e-9)


def _dcm_after(xi: float, p: float, tau: float) -> float:
    """The DCM ``tau`` later with the CoP held at ``p``, integrated (``exact_tick``, 1 ms)."""
    x, v = xi, 0.0  # a CoM at rest at the DCM: xi = x + v / omega
    for _ in range(round(tau / 0.001)):
        x, v = exact_tick(x, v, OMEGA, 0.001, p, 0.0, 20.2)
    return dcm(x, v, OMEGA)


@SETTINGS
@given(stance(), small, small, st.floats(0.0, 0.2), st.floats(0.0, 0.08))
def test_the_lift_cop_brings_the_dcm_into_its_band_soonest(feet, xi_x, xi_y, bx, by):
    """Held for the returned ``tau``, the returned CoP takes the DCM into both bands (the LIP
    integrated tick by tick, against the closed form the law inverts); it lies in the hull;
    no CoP of the hull does it a step sooner (the law with a shorter horizon finds none)."""
    poly = support_polygon(feet, 0.03, 0.001)
    (x_f, y_f), _ = feet
    band_x, band_y = (x_f - bx, x_f + bx), (y_f, y_f + by)
    res = lift_cop(poly, xi_x, xi_y, band_x, band_y, OMEGA, xi_x, xi_y, 0.02, 0.3)
    assume(res is not None)
    (px, py), tau = res
    assert contains(poly, px, py, 1e-9)
    for xi, p, (lo, hi) in ((xi_x, px, band_x), (xi_y, py, band_y)):
        after = _dcm_after(xi, p, tau)
        assert lo - 1e-9 <= after <= hi + 1e-9
    if tau > 0.02 + 1e-12:
        assert lift_cop(poly, xi_x, xi_y, band_x, band_y, OMEGA, xi_x, xi_y, 0.02,
                        tau - 0.02) is None  # fmt: skip


def test_a_dcm_outside_the_support_on_the_far_side_gets_no_lift_cop():
    """A frontal DCM beyond the foot to be lifted, outside the support: ``xi_dot = omega (xi -
    p)`` with ``p`` in the support only drives it further out, so no CoP brings it back over
    the stance foot; the law says so (None) instead of returning an edge."""
    feet = ((0.0, 0.1), (0.0, -0.1))  # stance: the first; the lifted foot at y = -0.1
    poly = support_polygon(feet, 0.03, 0.001)
    assert lift_cop(poly, 0.0, -0.15, (-0.1, 0.1), (0.05, 0.1), OMEGA, 0.0, 0.0, 0.02, 0.3) is None
    # inside the support, nearer the lifted foot: the CoP lies beyond the DCM, toward that foot
    (_, py), tau = lift_cop(poly, 0.0, -0.02, (-0.1, 0.1), (0.05, 0.1), OMEGA, 0.0, 0.0,
                             0.02, 0.3)  # fmt: skip
    assert py < -0.02 and tau <= 0.3


# ---- the controller ----------------------------------------------------------------------------
PLAN = {
    "robot": {"body": {"foot_width_m": 0.002}},
    "controller": {"balance": {"capture_margin_m": 0.04, "refused_lift_shift_s": 0.1,
                               "max_lift_wait_s": 0.03, "plan_lift_cop": True}},
}  # fmt: skip
"""``examples/lip-line-feet.toml`` less its ``double_support_cop``."""


def _with(mode: str) -> dict:
    cfg = {k: dict(v) for k, v in PLAN.items()}
    cfg["robot"]["double_support_cop"] = mode
    return cfg


def test_the_controller_commands_only_cops_the_feet_can_realise():
    """With ``plan_lift_cop`` the box plant (which would realise any CoP of the box) never
    has a double-support CoP outside the feet's hull: the command already lies in it."""
    from telelocomotion.experiments.run import setup_experiment

    setup = setup_experiment("walk", seed=1, config=_with("box"))
    plant = setup.plant
    ticks = []
    advance = plant.advance

    def record(dt_s, command, push_n=(0.0, 0.0)):
        before = plant.support
        s = advance(dt_s, command, push_n)
        if before is Support.DOUBLE and s.support is Support.DOUBLE and not s.fell:
            ticks.append(s)
        return s

    plant.advance = record
    setup.simulation().run(setup.settings.duration_s)
    hl, hw = plant._half_l, plant._half_w
    assert len(ticks) > 500
    for s in ticks:
        poly = support_polygon([(s.left.x_m, s.left.y_m), (s.right.x_m, s.right.y_m)], hl, hw)
        assert contains(poly, s.cop_x_m, s.cop_y_m, 1e-9)


def test_a_line_foot_walk_that_fell_on_the_hull_stands_with_the_plan(tmp_path):
    """Seed 2 of the line-foot LIP walk on the hull falls with round seven's settings
    (``test_support_polygon``); with the plan and the 0.03 s lift wait it walks past 1.0 m and
    stands (over seeds 0..19: 18/20 falls before, 0/20 now; docs/reproduction.md, round
    eight)."""
    from telelocomotion.experiments.run import run_experiment

    m = run_experiment("walk", tmp_path, seed=2, config=_with("hull"), figures=False).metrics
    assert not m["fell"] and not m["pilot_fell"]
    assert m["distance_m"] > 1.0
    assert m["parameters"]["controller"]["balance"]["plan_lift_cop"] is True


def test_the_plan_is_off_for_the_lip_on_for_the_full_body_and_refused_by_the_batch_engine():
    pytest.importorskip("mujoco")
    from telelocomotion.control.controller import BalanceParams, ControllerParams
    from telelocomotion.engines.batch.state import controller_params
    from telelocomotion.experiments.run import validate_config

    _, lip, _ = validate_config("walk", {}, "lip")
    _, body, _ = validate_config("walk", {}, "mujoco")
    assert not lip.balance.plan_lift_cop and lip.balance.max_lift_wait_s == pytest.approx(0.15)
    assert body.balance.plan_lift_cop and body.balance.max_lift_wait_s == pytest.approx(0.03)
    with pytest.raises(ValueError, match="plan_lift_cop"):
        controller_params(ControllerParams(balance=BalanceParams(plan_lift_cop=True)))
    off = ControllerParams(balance=BalanceParams(enabled=False, plan_lift_cop=True))
    assert controller_params(off).shape == controller_params(ControllerParams()).shape


def test_the_lift_bands_match_the_checks_they_stand_for():
    """The frontal band's far end (0.8 of what ``_can_lift`` admits) is admissible, and the
    distance ``_can_lift`` admits is where it stops admitting: the plan aims inside the check."""
    from telelocomotion.control.controller import REACH_SHARE, BalanceParams

    bal = BalanceParams(capture_margin_m=0.04)
    hw = 0.001
    d = (REACH_SHARE * bal.max_step_width_m + hw - bal.capture_margin_m) * math.exp(
        -OMEGA * bal.own_step_time_s
    )
    reach = lambda dd: dd * math.exp(OMEGA * bal.own_step_time_s) - hw + bal.capture_margin_m  # noqa: E731
    assert reach(REACH_SHARE * d) < REACH_SHARE * bal.max_step_width_m
    assert reach(d) == pytest.approx(REACH_SHARE * bal.max_step_width_m)
    assert 0.06 < d < 0.075  # the "about 6.9 cm" of docs/reproduction.md
