"""The support polygon: the CoPs a pair of flat feet can realise (world frame, m).

A foot is an axis-aligned rectangle, as the LIP plant's (``robots/lip.py``): a centre ``(x, y)``,
a half-length ``half_l`` along ``x`` and a half-width ``half_w`` along ``y``. A set of feet on
the ground can put its centre of pressure anywhere in the **convex hull** of their rectangles,
and nowhere else (the CoP is a weighted mean of contact points with nonnegative weights). The
paper's admissible set ``U`` of ``hybriddyn`` in double support is the axis-aligned box that
spans both feet; it contains the hull, and with feet that are staggered (walking) and narrow
(line feet) its corners lie far outside it.

- :func:`foot_corners`: one foot's four corners;
- :func:`convex_hull`: the convex hull of points (Andrew's monotone chain);
- :func:`support_polygon`: the hull of the feet's rectangles (one foot: its rectangle);
- :func:`contains`: the point-in-polygon test, with a distance tolerance;
- :func:`project`: the Euclidean projection onto the polygon (the nearest point; a point
  inside is returned unchanged);
- :func:`clip_to_box`: the part of a polygon inside an axis-aligned box;
- :func:`lift_cop`: the CoP in the polygon that brings the DCM into a box soonest (a
  double support's CoP for the lift that follows it, ``BalanceParams.plan_lift_cop``).

A **polygon** is a tuple of ``(x, y)`` vertices in counter-clockwise order, without repeated
or collinear vertices. A degenerate support (zero width and length, feet in line with zero
width) is a polygon of two vertices (a segment) or one (a point); every function takes those
too and divides by nothing that can be zero.

Not kernels (docs/architecture.md, "Laws and kernels"): they take tuples of points, not only
floats, and numba does not compile them; the batch engine does not use them (it refuses the
plant option that does, ``RobotParams.double_support_cop = "hull"``). Plain-float Python,
no numpy: the LIP plant calls :func:`project` on every double-support tick.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

__all__ = ["Point", "Polygon", "clip_to_box", "contains", "convex_hull", "foot_corners",
           "lift_cop", "project", "support_polygon"]  # fmt: skip

Point = tuple[float, float]
Polygon = tuple[Point, ...]


def foot_corners(x_m: float, y_m: float, half_l_m: float, half_w_m: float) -> Polygon:
    """The four corners of the foot centred at ``(x_m, y_m)``, counter-clockwise from
    ``(x - half_l, y - half_w)`` (repeated where a half-size is zero)."""
    return (
        (x_m - half_l_m, y_m - half_w_m),
        (x_m + half_l_m, y_m - half_w_m),
        (x_m + half_l_m, y_m + half_w_m),
        (x_m - half_l_m, y_m + half_w_m),
    )


def _cross(o: Point, a: Point, b: Point) -> float:
    """``(a - o) x (b - o)``: positive where ``o, a, b`` turn counter-clockwise."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points: Iterable[Point]) -> Polygon:
    """The convex hull of ``points``, counter-clockwise from the lowest ``(x, y)``; repeated
    and collinear points dropped (Andrew's monotone chain). All points equal: one vertex; all
    on a line: its two ends. No points: the empty tuple."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return tuple(pts)
    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return tuple(lower[:-1] + upper[:-1])


def support_polygon(feet: Sequence[Point], half_l_m: float, half_w_m: float) -> Polygon:
    """The support polygon of the feet centred at ``feet`` (world ``(x, y)`` each), each a
    ``2 half_l_m`` x ``2 half_w_m`` axis-aligned rectangle: the convex hull of their corners.
    One foot (single support): its rectangle. Two feet (double support): the set of CoPs the
    pair can realise, inside the box ``U`` that spans them."""
    return convex_hull(c for x, y in feet for c in foot_corners(x, y, half_l_m, half_w_m))


def _nearest_on_segment(a: Point, b: Point, x: float, y: float) -> Point:
    """The point of the segment ``a b`` nearest to ``(x, y)``. An axis-aligned segment clamps
    the one coordinate (exact, as a box clip is); a segment of zero length is its point."""
    ax, ay = a
    bx, by = b
    if ay == by:
        if ax == bx:
            return a
        lo, hi = (ax, bx) if ax < bx else (bx, ax)
        return (lo if x < lo else hi if x > hi else x), ay
    if ax == bx:
        lo, hi = (ay, by) if ay < by else (by, ay)
        return ax, (lo if y < lo else hi if y > hi else y)
    dx, dy = bx - ax, by - ay
    u = ((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy)  # > 0: a != b here
    if u <= 0.0:
        return a
    if u >= 1.0:
        return b
    return ax + u * dx, ay + u * dy


def _inside(polygon: Polygon, x: float, y: float) -> bool:
    """``(x, y)`` in the closed polygon of three or more vertices, no tolerance."""
    n = len(polygon)
    for i in range(n):
        ax, ay = polygon[i]
        bx, by = polygon[i + 1 - n]
        if not (bx - ax) * (y - ay) - (by - ay) * (x - ax) >= 0.0:  # NaN: outside
            return False
    return True


def _on_segment(a: Point, b: Point, x: float, y: float) -> bool:
    """``(x, y)`` exactly on the segment ``a b`` (collinear in floats, between its ends)."""
    dx, dy, ex, ey = b[0] - a[0], b[1] - a[1], x - a[0], y - a[1]
    if dx == 0.0 and dy == 0.0:  # a point
        return ex == 0.0 and ey == 0.0
    return dx * ey - dy * ex == 0.0 and 0.0 <= dx * ex + dy * ey <= dx * dx + dy * dy


def contains(polygon: Polygon, x: float, y: float, tol_m: float = 0.0) -> bool:
    """Whether ``(x, y)`` lies in the closed ``polygon`` or within ``tol_m`` of it (a
    polygon of three or more vertices: within ``tol_m`` of the inner side of every edge's
    line; a segment or a point: within ``tol_m`` of it). With no tolerance, a point this
    finds inside is one :func:`project` returns unchanged. The empty polygon contains nothing."""
    n = len(polygon)
    if n == 0:
        return False
    if n <= 2:
        if _on_segment(polygon[0], polygon[-1], x, y):
            return True
        qx, qy = _nearest_on_segment(polygon[0], polygon[-1], x, y)
        return (qx - x) ** 2 + (qy - y) ** 2 <= tol_m * tol_m
    if tol_m == 0.0:
        return _inside(polygon, x, y)
    for i in range(n):
        ax, ay = polygon[i]
        bx, by = polygon[i + 1 - n]
        dx, dy = bx - ax, by - ay
        # cross / |edge| is the signed distance to the edge's line, inside positive
        if not dx * (y - ay) - dy * (x - ax) >= -tol_m * (dx * dx + dy * dy) ** 0.5:  # NaN: out
            return False
    return True


def project(polygon: Polygon, x: float, y: float) -> Point:
    """The point of the convex ``polygon`` nearest to ``(x, y)`` (Euclidean). A point inside
    (:func:`contains` with no tolerance; on a segment: exactly on it) is returned unchanged,
    bit for bit; a point outside goes to the nearest point of the nearest edge. Where that
    edge is axis-aligned, the result is the box clip's, exactly. A point that is not finite
    has no nearest point: it goes to the polygon's first vertex (a CoP in the support, never a
    NaN). ``polygon`` must not be empty (a foot always has a support polygon)."""
    if not (math.isfinite(x) and math.isfinite(y)):
        return polygon[0]
    n = len(polygon)
    if n >= 3:
        if _inside(polygon, x, y):
            return x, y
    elif _on_segment(polygon[0], polygon[-1], x, y):  # a segment, or a point (n == 1)
        return x, y
    elif n == 2:
        return _nearest_on_segment(polygon[0], polygon[1], x, y)
    else:
        return polygon[0]
    best, best_d2 = polygon[0], float("inf")
    for i in range(n):
        q = _nearest_on_segment(polygon[i], polygon[i + 1 - n], x, y)
        d2 = (q[0] - x) ** 2 + (q[1] - y) ** 2
        if d2 < best_d2:
            best, best_d2 = q, d2
    return best


def clip_to_box(polygon: Polygon, x_lo: float, x_hi: float, y_lo: float, y_hi: float) -> Polygon:
    """The part of the convex ``polygon`` inside the box ``[x_lo, x_hi] x [y_lo, y_hi]``, as a
    polygon (Sutherland-Hodgman against the box's four sides, then :func:`convex_hull` to drop
    the repeated and collinear vertices the cuts leave); ``()`` if they do not meet. A segment
    or a point clips as the polygon it is."""
    pts = list(polygon)
    for axis, bound, keep_above in ((0, x_lo, True), (0, x_hi, False), (1, y_lo, True),
                                    (1, y_hi, False)):  # fmt: skip
        n = len(pts)
        if n == 0:
            return ()
        out = []
        for i in range(n):
            a, b = pts[i], pts[i + 1 - n]
            a_in = a[axis] >= bound if keep_above else a[axis] <= bound
            b_in = b[axis] >= bound if keep_above else b[axis] <= bound
            if a_in:
                out.append(a)
            if a_in != b_in:  # the edge crosses the side: a[axis] != b[axis]
                u = (bound - a[axis]) / (b[axis] - a[axis])
                q = (a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]))
                out.append((bound, q[1]) if axis == 0 else (q[0], bound))
        pts = out
    return convex_hull(pts) if pts else ()


def lift_cop(
    polygon: Polygon,
    xi_x_m: float,
    xi_y_m: float,
    band_x: tuple[float, float],
    band_y: tuple[float, float],
    omega: float,
    cop_x_m: float,
    cop_y_m: float,
    dt_s: float,
    horizon_s: float,
) -> tuple[Point, float] | None:
    """The CoP, held in ``polygon``, that brings the DCM into ``band_x x band_y`` soonest, and
    that time: ``((p_x, p_y), tau)``, or None if no CoP does within ``horizon_s``.

    With the CoP held at ``p``, ``xi(tau) = p + (xi - p) e^{omega tau}`` on each axis (the
    solution of ``xi_dot = omega (xi - p)``, from ``LIPeqmain``; equations.md section 1), so
    ``xi(tau)`` lies in ``[a, b]`` exactly when ``p`` lies between ``(a - xi e) / (1 - e)`` and
    ``(b - xi e) / (1 - e)``, ``e = e^{omega tau}``: a box of CoPs for each ``tau``. The first
    ``tau = k dt_s`` (``k = 1, 2, ...``) whose box meets ``polygon`` is returned, with the point
    of that meeting (:func:`clip_to_box`) nearest the commanded ``(cop_x_m, cop_y_m)``
    (:func:`project`): of the CoPs that are soonest, the one that departs least from the
    command. Both axes at once: with staggered narrow feet a CoP that moves the DCM sideways
    moves it forward too, so the axes cannot be saturated one at a time. The bands must be
    ordered (``lo <= hi``; a band with ``lo > hi`` is empty and gives None); ``omega``,
    ``dt_s`` and ``horizon_s`` positive.
    """
    (ax, bx), (ay, by) = band_x, band_y
    k_max = int(horizon_s / dt_s + 1e-9)
    for k in range(1, k_max + 1):
        e = math.exp(omega * k * dt_s)
        g = 1.0 / (1.0 - e)  # < 0: the band's ends swap
        x0, x1 = (bx - xi_x_m * e) * g, (ax - xi_x_m * e) * g
        y0, y1 = (by - xi_y_m * e) * g, (ay - xi_y_m * e) * g
        meet = clip_to_box(polygon, x0, x1, y0, y1)
        if meet:
            return project(meet, cop_x_m, cop_y_m), k * dt_s
    return None
