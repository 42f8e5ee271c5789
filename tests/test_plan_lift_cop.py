"""``BalanceParams.plan_lift_cop`` (issue 9, round eight) and its laws, ``laws.support.lift_cop``
and ``clip_to_box``.

Checked: the lift CoP against an integration of the LIP (``exact_tick``) held at it, its
minimality in time, the clip against sampled points; the controller commanding only CoPs the
feet can realise; a line-foot walk that falls on the hull standing with the rule; the rule off
for the LIP and on for the full body; the batch engine's refusal.
"""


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
    "controller": {"balance": {"capture_margin_m": 0.03, "refused_lift_shift_s": 0.1,
                               "max_lift_wait_s": 0.03, "plan_lift_cop": True,
                               "predict_landing_delay": True}},
}  # fmt: skip
"""``examples/lip-line-feet.toml`` less its ``double_support_cop`` (a test below checks the
two agree)."""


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


def _balance(cfg: dict, **kw) -> dict:
    out = {k: dict(v) for k, v in cfg.items()}
    out["controller"] = {"balance": {**cfg["controller"]["balance"], **kw}}
    return out


def test_the_plan_is_what_keeps_a_hull_line_foot_walk_up(tmp_path):
    """Seed 0 of the hull LIP walk, with round eight's 4 cm capture margin: with the 0.03 s
    lift wait and no plan the robot falls, with the plan and the LIP's 0.15 s wait it stands
    and walks past 1.0 m, and with both too (over seeds 0..19: 15/20, 0/20 and 0/20 falls;
    docs/reproduction.md, round eight). The plan, not the wait, keeps it up."""
    from telelocomotion.experiments.run import run_experiment

    def walk(name, **kw):
        cfg = _balance(_with("hull"), capture_margin_m=0.04, predict_landing_delay=False, **kw)
        return run_experiment("walk", tmp_path / name, seed=0, config=cfg, figures=False).metrics

    wait_only = walk("wait", plan_lift_cop=False)
    plan_only = walk("plan", max_lift_wait_s=0.15)
    both = walk("both")
    assert wait_only["fell"] and not wait_only["pilot_fell"]
    for m in (plan_only, both):
        assert not m["fell"] and not m["pilot_fell"] and m["distance_m"] > 1.0
    assert both["parameters"]["controller"]["balance"]["plan_lift_cop"] is True


def _refused_lift(dcm_y: float, vx: float = 0.0):
    """A controller in double support on staggered line feet (left ahead, 0.22 m apart), its
    pilot on the left foot with the lift pending, and the robot's state with its frontal DCM at
    ``dcm_y`` (CoM at rest sideways)."""
    from telelocomotion.control.controller import (
        BalanceParams,
        ControllerParams,
        TelelocomotionController,
    )
    from telelocomotion.ports import FootState, RobotState
    from telelocomotion.robots.lip import RobotParams

    body = RobotParams().body.with_(foot_width_m=0.002)
    bal = BalanceParams(capture_margin_m=0.04, plan_lift_cop=True)
    c = TelelocomotionController(ControllerParams(robot=body, balance=bal))
    s = c.state
    s.started, s.pilot_support, s.pilot_step_pending = True, Support.LEFT, True
    left, right = FootState(0.10, 0.11, 0.0, 100.0), FootState(0.0, -0.11, 0.0, 100.0)
    r = RobotState(0.0, 0.08, vx, dcm_y, 0.0, left, right, Support.DOUBLE, 0.05, 0.0)
    return c, r


@pytest.mark.parametrize("dcm_y", [-0.05, -0.02, 0.0, 0.02])
def test_the_planned_cop_held_makes_a_refused_lift_admissible_in_time(dcm_y):
    """The controller's own check refuses the lift onto the left foot (the frontal DCM too far
    toward the right foot); held, the planned CoP (the LIP integrated tick by tick) brings the
    DCM to where ``_can_lift`` admits the lift within ``PLAN_HORIZON_S``, and it is a CoP the
    feet can realise."""
    from telelocomotion.control.controller import PLAN_HORIZON_S
    from telelocomotion.ports import Side

    c, r = _refused_lift(dcm_y)
    assert not c._can_lift(r, Side.LEFT)
    px, py = c._plan_cop(r, 0.3, -0.3)  # the laws' command: far ahead and to the right
    poly = support_polygon([(r.left.x_m, r.left.y_m), (r.right.x_m, r.right.y_m)], 0.03, 0.001)
    assert contains(poly, px, py, 1e-12)
    x, vx, y, vy = r.com_x_m, r.com_vx_mps, r.com_y_m, r.com_vy_mps
    w = c._wr
    for _ in range(round(PLAN_HORIZON_S / 0.001)):
        x, vx = exact_tick(x, vx, w, 0.001, px, 0.0, 20.2)
        y, vy = exact_tick(y, vy, w, 0.001, py, 0.0, 20.2)
        if c._can_lift(r._replace(com_x_m=x, com_vx_mps=vx, com_y_m=y, com_vy_mps=vy), Side.LEFT):
            break
    else:
        pytest.fail("the lift was never admitted")
    assert c._sagittal_reach_ok(r._replace(com_x_m=x, com_vx_mps=vx), Side.LEFT)


def test_a_dcm_beyond_the_foot_to_lift_gets_the_command_on_the_hull():
    """A frontal DCM outside the support beyond the right foot: no CoP brings it over the left
    foot, so the plan falls back to the command projected onto the hull (never outside it)."""
    from telelocomotion.ports import Side

    c, r = _refused_lift(-0.16)
    assert not c._can_lift(r, Side.LEFT)
    poly = support_polygon([(r.left.x_m, r.left.y_m), (r.right.x_m, r.right.y_m)], 0.03, 0.001)
    xs, ys = [v[0] for v in poly], [v[1] for v in poly]
    cmd = (0.3, -0.3)
    box = (min(max(cmd[0], min(xs)), max(xs)), min(max(cmd[1], min(ys)), max(ys)))
    assert c._plan_cop(r, *cmd) == project(poly, *box)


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


def test_the_example_is_the_plan_config_on_the_hull():
    from pathlib import Path

    from telelocomotion.config import load_toml

    cfg = load_toml(Path(__file__).resolve().parents[1] / "examples" / "lip-line-feet.toml")
    assert cfg == _with("hull")


def test_the_lift_bands_match_the_checks_they_stand_for():
    """The frontal band's far end (``REACH_SHARE`` of ``_frontal_admissible_m``) is admitted
    by ``_can_lift``, and just past ``_frontal_admissible_m`` the lift is refused: the plan
    aims inside the controller's own check. The admissible distance is the "about 6.9 cm" of
    docs/reproduction.md."""
    from telelocomotion.control.controller import REACH_SHARE
    from telelocomotion.ports import Side

    c, r = _refused_lift(0.0)
    d = c._frontal_admissible_m()
    assert 0.06 < d < 0.075
    foot_y = r.left.y_m  # the stance foot; the lifted (right) foot lies toward -y
    inside = r._replace(com_y_m=foot_y - REACH_SHARE * d)
    past = r._replace(com_y_m=foot_y - 1.001 * d)
    assert c._can_lift(inside, Side.LEFT)
    assert not c._can_lift(past, Side.LEFT)
    assert c._frontal_lift_gap(inside, Side.LEFT) < 0.0 < c._frontal_lift_gap(past, Side.LEFT)
