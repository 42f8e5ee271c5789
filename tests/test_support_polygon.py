"""The support polygon (``laws/support.py``) and the LIP plant's ``double_support_cop`` option.

The box that spans both feet (the paper's ``U`` of ``hybriddyn``) holds CoPs no pair of feet can
produce once the feet are staggered and narrow; ``double_support_cop = "hull"`` projects the
double-support CoP onto the convex hull of both feet instead. Checked here: the geometry
(hypothesis properties of the hull and the projection, degenerate feet included), the plant in
both modes over seeded line-foot walks, the configuration, and the finding itself (a line-foot
walk that stands on the box falls on the hull).
"""

import dataclasses
import math
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from telelocomotion.config import ConfigError, load_toml
from telelocomotion.laws.support import (
    contains,
    convex_hull,
    foot_corners,
    project,
    support_polygon,
)
from telelocomotion.ports import RobotCommand, Support
from telelocomotion.robots.lip import RobotParams, RobotPlant

SETTINGS = settings(max_examples=300, derandomize=True, deadline=None)
TOL = 1e-12

coord = st.integers(-600_000, 600_000).map(lambda i: i * 1e-6)
"""A foot coordinate, m, on a micrometre grid (no subnormal offsets: near-collinear to the
last bit is no foot placement, and makes "strictly convex" a matter of rounding)."""
half = st.one_of(st.just(0.0), st.just(0.001), st.integers(0, 80_000).map(lambda i: i * 1e-6))


@st.composite
def feet(draw):
    """Two feet (centres, half-length, half-width): staggered, side by side, in line, or at
    the same place, with lengths and widths down to zero."""
    lx, ly = draw(coord), draw(coord)
    kind = draw(st.sampled_from(["free", "same", "same_x", "same_y"]))
    rx, ry = draw(coord), draw(coord)
    if kind == "same":
        rx, ry = lx, ly
    elif kind == "same_x":
        rx = lx
    elif kind == "same_y":
        ry = ly
    return (lx, ly), (rx, ry), draw(half), draw(half)


def _bits(p):
    return struct.pack("<2d", *p)


def _dist(a, b):
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _boundary(poly, n=200):
    """Points of the polygon's boundary, ``n`` per edge, vertices included."""
    for i, a in enumerate(poly):
        b = poly[(i + 1) % len(poly)]
        for k in range(n + 1):
            u = k / n
            yield a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])


# ---- the geometry ------------------------------------------------------------------------------
@SETTINGS
@given(f=feet())
def test_the_hull_is_convex_counter_clockwise_holds_every_corner_and_lies_in_the_box(f):
    (lx, ly), (rx, ry), hl, hw = f
    poly = support_polygon([(lx, ly), (rx, ry)], hl, hw)
    n = len(poly)
    assert 1 <= n <= 8 and len(set(poly)) == n
    if n >= 3:  # strictly convex, counter-clockwise: every turn to the left
        for i in range(n):
            (ax, ay), (bx, by), (cx, cy) = poly[i], poly[(i + 1) % n], poly[(i + 2) % n]
            assert (bx - ax) * (cy - by) - (by - ay) * (cx - bx) > 0.0
    for x, y in (*foot_corners(lx, ly, hl, hw), *foot_corners(rx, ry, hl, hw), (lx, ly), (rx, ry)):
        assert contains(poly, x, y, TOL)
    x_lo, x_hi = min(lx, rx) - hl, max(lx, rx) + hl
    y_lo, y_hi = min(ly, ry) - hw, max(ly, ry) + hw
    for x, y in poly:  # a vertex is a corner of a foot, so the hull lies in the box U
        assert x_lo <= x <= x_hi and y_lo <= y <= y_hi


@SETTINGS
@given(f=feet(), x=st.floats(-1.0, 1.0), y=st.floats(-1.0, 1.0))
def test_the_projection_is_the_nearest_point_of_the_hull(f, x, y):
    (lx, ly), (rx, ry), hl, hw = f
    poly = support_polygon([(lx, ly), (rx, ry)], hl, hw)
    q = project(poly, x, y)
    assert contains(poly, *q, TOL)  # inside within 1e-12
    if contains(poly, x, y):
        assert _bits(q) == _bits((x, y))  # a point inside is unchanged, bit for bit
    q2 = project(poly, *q)  # idempotent
    assert _dist(q2, q) <= TOL
    d = _dist(q, (x, y))
    for b in _boundary(poly):  # no sampled boundary point is closer
        assert _dist(b, (x, y)) >= d - TOL
    for v in poly:  # the projection's characterisation on a convex set: (p - q).(v - q) <= 0
        assert (x - q[0]) * (v[0] - q[0]) + (y - q[1]) * (v[1] - q[1]) <= TOL


@SETTINGS
@given(f=feet(), a=st.floats(0.0, 1.0), b=st.floats(0.0, 1.0), c=st.floats(0.0, 1.0))
def test_a_point_of_the_feet_is_left_where_it_is(f, a, b, c):
    """A point on a foot (its centre exactly; any point of a rectangle or between two such
    points within rounding) is where the pair can put its CoP: projecting it moves nothing."""
    (lx, ly), (rx, ry), hl, hw = f
    poly = support_polygon([(lx, ly), (rx, ry)], hl, hw)
    for p in ((lx, ly), (rx, ry)):
        assert _bits(project(poly, *p)) == _bits(p)
    p = (lx + (2 * a - 1) * hl, ly + (2 * b - 1) * hw)  # on the left foot
    r = (rx + (2 * b - 1) * hl, ry + (2 * a - 1) * hw)  # on the right foot
    m = (p[0] + c * (r[0] - p[0]), p[1] + c * (r[1] - p[1]))
    for s in (p, r, m):
        assert _dist(project(poly, *s), s) <= TOL


@SETTINGS
@given(x=coord, y=coord, dy=coord, hl=half, hw=half, px=st.floats(-1.0, 1.0),
       py=st.floats(-1.0, 1.0))  # fmt: skip
def test_feet_side_by_side_make_the_box_and_project_as_the_box_clips(x, y, dy, hl, hw, px, py):
    """Feet at the same ``x`` (standing): the hull is the box, and the projection is the box's
    per-axis clip, bit for bit, so the option changes nothing until the feet are staggered."""
    poly = support_polygon([(x, y), (x, y + dy)], hl, hw)
    x_lo, x_hi = x - hl, x + hl
    y_lo, y_hi = min(y, y + dy) - hw, max(y, y + dy) + hw
    clip = (min(max(px, x_lo), x_hi), min(max(py, y_lo), y_hi))
    assert _bits(project(poly, px, py)) == _bits(clip)


def test_degenerate_supports_divide_by_nothing():
    assert support_polygon([(0.1, 0.2), (0.1, 0.2)], 0.0, 0.0) == ((0.1, 0.2),)
    assert project(((0.1, 0.2),), 3.0, -4.0) == (0.1, 0.2)
    assert project(((0.1, 0.2),), 0.1, 0.2) == (0.1, 0.2)
    seg = support_polygon([(0.0, 0.0), (0.3, 0.1)], 0.0, 0.0)  # point feet: a segment
    assert seg == ((0.0, 0.0), (0.3, 0.1))
    assert project(seg, -1.0, 0.0) == (0.0, 0.0) and project(seg, 1.0, 0.5) == (0.3, 0.1)
    q = project(seg, 0.1, 0.2)
    assert abs((q[0] - 0.1) * 0.3 + (q[1] - 0.2) * 0.1) <= TOL  # the normal foot of the point
    line = support_polygon([(0.0, 0.0), (0.2, 0.0)], 0.03, 0.0)  # line feet in line
    assert line == ((-0.03, 0.0), (0.23, 0.0))
    assert project(line, 0.1, 0.5) == (0.1, 0.0)
    assert convex_hull([]) == () and not contains((), 0.0, 0.0)
    one = support_polygon([(0.0, 0.0)], 0.03, 0.015)  # single support: the foot's rectangle
    assert one == ((-0.03, -0.015), (0.03, -0.015), (0.03, 0.015), (-0.03, 0.015))


def test_the_box_holds_cops_that_no_line_feet_can_make():
    """Staggered line feet (0.002 m wide, 0.2 m step, 0.09 m apart): the box's free corner
    lies more than 5 cm outside the feet's hull (docs/architecture.md, the double-support
    CoP)."""
    poly = support_polygon([(0.0, 0.046), (0.2, -0.046)], 0.03, 0.001)
    corner = (0.23, 0.047)  # the box's front-left corner: in U, far from both feet
    assert not contains(poly, *corner, 0.01)
    assert _dist(project(poly, *corner), corner) > 0.05


# ---- the plant -------------------------------------------------------------------------------
LINE_FEET = {
    "robot": {"body": {"foot_width_m": 0.002}},
    "controller": {"balance": {"capture_margin_m": 0.04, "refused_lift_shift_s": 0.1}},
}
"""The line-foot LIP walk the finding was measured on (``examples/lip-line-feet.toml``), less its
``double_support_cop``."""


def _config(mode: str) -> dict:
    cfg = {k: dict(v) for k, v in LINE_FEET.items()}
    cfg["robot"]["double_support_cop"] = mode
    return cfg


class _Recording:
    """A RobotPlant that records every tick's command and the state it reported after it."""

    def __init__(self, plant: RobotPlant) -> None:
        self.plant, self.ticks = plant, []

    def __getattr__(self, name):
        return getattr(self.plant, name)

    def advance(self, dt_s, command, push_n=(0.0, 0.0)):
        s = self.plant.advance(dt_s, command, push_n)
        self.ticks.append((command, s, self.plant.support_box()))
        return s


def _walk(mode: str, seed: int) -> tuple[RobotPlant, list]:
    from telelocomotion.experiments.run import setup_experiment

    setup = setup_experiment("walk", seed=seed, config=_config(mode))
    rec = _Recording(setup.plant)
    setup.plant = rec
    setup.simulation().run(setup.settings.duration_s)
    return setup.plant.plant, rec.ticks


def _clip(v, lo, hi):
    return lo if v < lo else hi if v > hi else v


@pytest.mark.parametrize("seed", [1, 4])
def test_the_hull_plant_keeps_every_double_support_cop_in_the_feet_hull(seed):
    """Over a seeded line-foot walk in ``"hull"`` mode: every double-support CoP the plant
    reports lies in the hull of the feet it reports (within 1e-12) and is the projection of the
    command onto it; single support is the stance foot's clip, as in the box. The projection
    did work: some commands in the box were outside the hull."""
    plant, ticks = _walk("hull", seed)
    hl, hw = plant._half_l, plant._half_w
    ds = moved = 0
    for cmd, s, (x_lo, x_hi, y_lo, y_hi) in ticks:
        if s.fell:
            break
        cx = cmd.cop_x_m if math.isfinite(cmd.cop_x_m) else None
        cy = cmd.cop_y_m if math.isfinite(cmd.cop_y_m) else None
        assert cx is not None and cy is not None  # the controller commands a CoP every tick
        if s.support is Support.DOUBLE:
            ds += 1
            poly = support_polygon([(s.left.x_m, s.left.y_m), (s.right.x_m, s.right.y_m)], hl, hw)
            assert contains(poly, s.cop_x_m, s.cop_y_m, TOL)
            assert (s.cop_x_m, s.cop_y_m) == project(poly, cx, cy)
            clip = (_clip(cx, x_lo, x_hi), _clip(cy, y_lo, y_hi))
            moved += _dist(clip, (s.cop_x_m, s.cop_y_m)) > 1e-3
        else:
            assert (s.cop_x_m, s.cop_y_m) == (_clip(cx, x_lo, x_hi), _clip(cy, y_lo, y_hi))
    assert ds > 500 and moved > 10


def test_the_box_plant_clips_to_the_box_and_leaves_the_hull():
    """``"box"`` (the default, the paper's ``U``): every CoP is the per-axis clip of the
    command to ``support_box`` bit for bit, as before the option; on the same line-foot walk
    some double-support CoPs lie well outside the feet's hull, which the hull mode removes."""
    assert RobotParams() == RobotParams(double_support_cop="box")
    plant, ticks = _walk("box", 1)
    hl, hw = plant._half_l, plant._half_w
    outside = 0
    for cmd, s, (x_lo, x_hi, y_lo, y_hi) in ticks:
        if s.fell:
            break
        clip = (_clip(cmd.cop_x_m, x_lo, x_hi), _clip(cmd.cop_y_m, y_lo, y_hi))
        assert _bits((s.cop_x_m, s.cop_y_m)) == _bits(clip)
        if s.support is Support.DOUBLE:
            poly = support_polygon([(s.left.x_m, s.left.y_m), (s.right.x_m, s.right.y_m)], hl, hw)
            outside += not contains(poly, s.cop_x_m, s.cop_y_m, 0.005)
    assert outside > 10


def test_standing_side_by_side_the_two_modes_are_the_same_plant():
    """The feet start side by side, where the hull is the box: the same commands (in and
    out of the support, non-finite too) give the two modes the same states, bit for bit."""
    box, hull = RobotPlant(), RobotPlant(RobotParams(double_support_cop="hull"))
    for k in range(400):
        cx = 0.2 * math.sin(0.05 * k) if k % 37 else math.nan
        cy = 0.15 * math.cos(0.031 * k) if k % 41 else math.inf
        cmd = RobotCommand(cx, cy, Support.DOUBLE)
        a, b = box.advance(0.001, cmd), hull.advance(0.001, cmd)
        assert repr(tuple(a)) == repr(tuple(b))  # repr: every float's bits, signed zeros too
    assert box.support_polygon() == hull.support_polygon()


def test_single_support_is_the_stance_foot_in_both_modes():
    hull = RobotPlant(RobotParams(double_support_cop="hull"))
    box = RobotPlant()
    for p in (box, hull):
        p.advance(0.001, RobotCommand(0.0, 0.0, Support.LEFT, 0.1, -0.046, 0.05))
    for cmd in (RobotCommand(0.5, -0.5, Support.LEFT, 0.2, -0.046, 0.05),
                RobotCommand(-0.5, 0.5, Support.LEFT, 0.2, -0.046, 0.05)):  # fmt: skip
        assert tuple(box.advance(0.001, cmd)) == tuple(hull.advance(0.001, cmd))
    assert hull.support_polygon() == support_polygon([tuple(hull.feet[0][:2])], 0.03, 0.015)


def test_a_staggered_double_support_projects_where_the_box_clips():
    """Land the right foot 0.2 m ahead: a CoP asked for beyond the box's free (front-left)
    corner is clipped to that corner by the box, which no foot touches, and put on the hull's
    diagonal edge, between the two feet's front-left corners, by the hull."""
    plants = RobotPlant(), RobotPlant(RobotParams(double_support_cop="hull"))
    for p in plants:
        p.advance(0.001, RobotCommand(0.0, 0.0, Support.LEFT, 0.2, -0.046, 0.05))
        p.advance(0.001, RobotCommand(0.0, 0.0, Support.DOUBLE, 0.2, -0.046, 0.0))
        assert p.support is Support.DOUBLE
    box, hull = (p.advance(0.001, RobotCommand(0.25, 0.08, Support.DOUBLE)) for p in plants)
    corner = (0.2 + 0.03, 0.04585 + 0.015)
    assert (box.cop_x_m, box.cop_y_m) == corner
    poly = plants[1].support_polygon()
    assert poly == support_polygon([(0.0, 0.04585), (0.2, -0.046)], 0.03, 0.015)
    assert len(poly) == 6 and corner not in poly
    assert not contains(poly, *corner, 0.01)
    assert (hull.cop_x_m, hull.cop_y_m) == project(poly, 0.25, 0.08)
    (ax, ay), (bx, by) = (0.03, 0.04585 + 0.015), (0.23, -0.046 + 0.015)
    assert ax < hull.cop_x_m < bx and by < hull.cop_y_m < ay  # inside the diagonal edge
    assert abs((bx - ax) * (hull.cop_y_m - ay) - (by - ay) * (hull.cop_x_m - ax)) < TOL


# ---- configuration -----------------------------------------------------------------------------
def test_the_option_is_validated_and_set_from_robot_in_a_config():
    from telelocomotion.experiments.run import validate_config

    for bad in ("Hull", "polygon", ""):
        with pytest.raises(ValueError, match=r"double_support_cop must be one of \('box', 'hull'"):
            RobotParams(double_support_cop=bad)
    _, _, robot = validate_config("walk", {"robot": {"double_support_cop": "hull"}})
    assert robot.double_support_cop == "hull" and robot.body.foot_width_m == 0.03
    with pytest.raises(ConfigError, match="double_support_cop must be one of"):
        validate_config("walk", {"robot": {"double_support_cop": "convex"}})
    with pytest.raises(ConfigError, match=r"robot\.double_support_cop must be a string"):
        validate_config("walk", {"robot": {"double_support_cop": 1}})
    plant = RobotPlant(robot)
    assert plant.metadata()["double_support_cop"] == "hull"
    assert RobotPlant().metadata()["double_support_cop"] == "box"


def test_the_line_foot_example_runs_the_hull():
    """``examples/lip-line-feet.toml``: line feet, the CoP in their hull, the full body's
    controller settings (``FULL_BODY_CONTROLLER``), the same as the finding's walk."""
    from telelocomotion.experiments.run import validate_config
    from telelocomotion.robots.mujoco.config import FULL_BODY_CONTROLLER

    cfg = load_toml(Path(__file__).resolve().parents[1] / "examples" / "lip-line-feet.toml")
    _, ctrl, robot = validate_config("walk", cfg)
    assert robot == dataclasses.replace(
        RobotParams(), body=RobotParams().body.with_(foot_width_m=0.002), double_support_cop="hull"
    )
    for key, value in FULL_BODY_CONTROLLER["balance"].items():
        assert getattr(ctrl.balance, key) == value
    assert set(cfg["controller"]["balance"]) == set(FULL_BODY_CONTROLLER["balance"])


# ---- the finding ---------------------------------------------------------------------------------
def test_a_line_foot_walk_that_stands_on_the_box_falls_on_the_hull(tmp_path):
    """Seed 2 of the line-foot LIP walk (``refused_lift_shift_s = 0.1``): on the box the robot
    walks the whole run; with its double-support CoP held to the feet's hull it falls, the pilot
    still up. The box's corners had been holding it (over seeds 0..19: 1/20 falls on the box,
    18/20 on the hull)."""
    from telelocomotion.experiments.run import run_experiment

    box = run_experiment("walk", tmp_path / "box", seed=2, config=_config("box"),
                         figures=False).metrics  # fmt: skip
    hull = run_experiment("walk", tmp_path / "hull", seed=2, config=_config("hull"),
                          figures=False).metrics  # fmt: skip
    assert not box["fell"] and not box["pilot_fell"]
    assert hull["fell"] and not hull["pilot_fell"]
    assert hull["parameters"]["robot"]["double_support_cop"] == "hull"
    assert box["parameters"]["robot"]["double_support_cop"] == "box"
