"""The reduced-order robot plant (paper section ``robotmodel``): Tello as two decoupled LIPs.

Inputs each tick: a :class:`RobotCommand` (desired CoP, support phase, swing-foot target) and an
external push on the CoM. Output: a :class:`RobotState`, world frame. Massless legs, line feet,
swing-leg dynamics ignored (the swing foot is where it is commanded to be).

- **CoP saturation.** The commanded CoP is clipped to the set ``U`` of ``hybriddyn``: the stance
  foot's rectangle (length x width) in single support, the box spanning both feet in double.
  With ``RobotParams.double_support_cop = "hull"`` the double-support CoP is instead projected
  (Euclidean nearest point, :func:`laws.support.project`) onto the convex hull of both feet's
  rectangles, the CoPs a real pair of feet can realise: with staggered narrow feet (line feet,
  walking) the box's corners lie far outside that hull, and a LIP that uses them stands where a
  body with legs (``robots/mujoco/``) cannot. A non-finite commanded coordinate is the CoM's,
  as in the box, and then projected.
- **Integration.** Each plane is integrated exactly over the tick with :func:`lipm.exact_tick`
  (``LIPeqmain`` with the push as ``F_ext`` of ``robotCoMdyn``).
- **Transitions.** DSP -> SSP when the command names a stance foot (the other foot lifts).
  SSP -> DSP (touch-down) when the command asks for double support with the swing target on the
  ground (``swing_z_m <= 0``); the foot lands where it was commanded. The stance-frame state
  then takes the reset ``discretemap`` at the next lift-off, when the stance frame changes; in
  the world frame, which this plant integrates in, the reset is the identity.
- **Foot loads.** Vertical dynamics are ignored, so the feet carry the robot's weight ``m g``:
  all of it on the stance foot in single support, shared by the lever rule on the applied CoP
  in double support (``lever_rule_loads``, equations.md section 4); what load cells would read.
  The same rule, on the frontal CoP alone, in both ``double_support_cop`` modes (the hull lies
  inside the box, so the loads stay in ``[0, m g]`` and sum to ``m g``).
- **Falling.** The robot has fallen when its DCM leaves the region that one maximum step could
  still capture: ``|xi_x - c_x| > max_step_m + l_f/2`` or ``|xi_y - c_y| > max_lateral_m``, with
  ``c`` the centre of the current support, or when the CoM strays further than ``h`` from it
  (the leg would be past 45 degrees). Once fallen, the state freezes and ``fell`` stays true.
  The centre is the box's in both ``double_support_cop`` modes: the option changes the CoP only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from telelocomotion._records import to_plain
from telelocomotion._validate import positive
from telelocomotion.laws.gait import lever_rule_loads
from telelocomotion.laws.lipm import dcm, discrete_map, exact_tick
from telelocomotion.laws.support import Polygon, convex_hull, project, support_polygon
from telelocomotion.params import TELLO, Body
from telelocomotion.ports import FootState, ReducedModel, RobotCommand, RobotState, Support

__all__ = ["DOUBLE_SUPPORT_COPS", "RobotParams", "RobotPlant"]

DOUBLE_SUPPORT_COPS = ("box", "hull")
"""The double-support CoP sets ``RobotParams.double_support_cop`` chooses from."""


@dataclass(frozen=True, slots=True)
class RobotParams:
    """Plant parameters. Defaults: Tello (Table ``paramtable``) and the lab's step bound."""

    body: Body = TELLO
    stance_width_m: float = 0.0917
    """Initial distance between the feet, m: a 0.20 m human stance scaled by h_R/h_H."""
    max_step_m: float = 0.5
    """Longest step the robot can take, m (lab saturation of ``steplengtheqfinal``)."""
    max_lateral_m: float = 0.30
    """Largest frontal DCM offset a crossover or side step could still capture, m."""
    double_support_cop: str = "box"
    """Where the plant puts a double-support CoP (the module docstring's CoP saturation):
    ``"box"``, clipped to the box spanning both feet (the paper's ``U`` of ``hybriddyn``, the
    default), or ``"hull"``, projected onto the convex hull of both feet's rectangles (what a
    real pair of feet can realise; the line-foot LIP as a surrogate of the full body,
    ``examples/lip-line-feet.toml``). Single support is the stance foot's rectangle in both.
    The batch engine runs ``"box"`` only."""

    def reduced_model(self) -> ReducedModel:
        """The controller's model of this plant: its own body and step bound."""
        return ReducedModel(self.body, self.max_step_m)

    def __post_init__(self) -> None:
        positive("stance_width_m", self.stance_width_m)
        positive("max_step_m", self.max_step_m)
        positive("max_lateral_m", self.max_lateral_m)
        if self.double_support_cop not in DOUBLE_SUPPORT_COPS:
            raise ValueError(
                f"double_support_cop must be one of {DOUBLE_SUPPORT_COPS}, "
                f"got {self.double_support_cop!r}"
            )


class RobotPlant:
    """Two decoupled non-passive LIPs with line feet; see the module docstring."""

    def __init__(
        self,
        params: RobotParams | None = None,
        *,
        origin_x_m: float = 0.0,
        origin_y_m: float = 0.0,
        t0_s: float = 0.0,
    ) -> None:
        self.params = params or RobotParams()
        b = self.params.body
        self._m, self._w, self._h = b.mass_kg, b.omega, b.com_height_m
        self._weight = b.weight_n
        self._half_l, self._half_w = 0.5 * b.foot_length_m, 0.5 * b.foot_width_m
        self._fall_x = self.params.max_step_m + self._half_l
        self._fall_y = self.params.max_lateral_m
        self._hull = self.params.double_support_cop == "hull"
        self._hull_feet: tuple[float, float, float, float] | None = None
        self._hull_polygon: Polygon = ()
        half = 0.5 * self.params.stance_width_m
        self.t = t0_s
        self.x, self.vx = origin_x_m, 0.0
        self.y, self.vy = origin_y_m, 0.0
        self.feet = [[origin_x_m, origin_y_m + half, 0.0], [origin_x_m, origin_y_m - half, 0.0]]
        self.support = Support.DOUBLE
        self.cop_x, self.cop_y = origin_x_m, origin_y_m
        self.fell = False
        self.touchdowns = 0
        self.liftoffs = 0
        # Stance frame (discretemap): CoM relative to the latched stance foot.
        self.stance_x = origin_x_m
        self.x_stance = 0.0

    # ------------------------------------------------------------------ outputs
    def reduced_model(self) -> ReducedModel:
        """The controller's model of this robot: this plant's own body and step bound."""
        return self.params.reduced_model()

    def metadata(self) -> dict:
        return to_plain(self.params)

    def foot_loads(self) -> tuple[float, float]:
        """``(F_left, F_right)``, N: the module docstring's foot loads."""
        s, w = self.support, self._weight
        if s is Support.LEFT:
            return w, 0.0
        if s is Support.RIGHT:
            return 0.0, w
        return lever_rule_loads(w, self.cop_y, self.feet[0][1], self.feet[1][1])

    def state(self) -> RobotState:
        lf, rf = self.feet
        fl, fr = self.foot_loads()
        return RobotState(
            self.t,
            self.x,
            self.vx,
            self.y,
            self.vy,
            FootState(lf[0], lf[1], lf[2], fl),
            FootState(rf[0], rf[1], rf[2], fr),
            self.support,
            self.cop_x,
            self.cop_y,
            self.fell,
        )

    def support_box(self) -> tuple[float, float, float, float]:
        """``(x_lo, x_hi, y_lo, y_hi)`` of the admissible CoP set ``U`` (world frame)."""
        hl, hw = self._half_l, self._half_w
        s = self.support
        if s is Support.DOUBLE:
            (lx, ly, _), (rx, ry, _) = self.feet
            return (min(lx, rx) - hl, max(lx, rx) + hl, min(ly, ry) - hw, max(ly, ry) + hw)
        fx, fy, _ = self.feet[0 if s is Support.LEFT else 1]
        return fx - hl, fx + hl, fy - hw, fy + hw

    def support_polygon(self) -> Polygon:
        """The CoPs this plant realises now, as a counter-clockwise polygon (world frame,
        :mod:`laws.support`): the stance foot's rectangle in single support; in double support
        the box :meth:`support_box` (``"box"``) or the convex hull of both feet (``"hull"``)."""
        if self._hull and self.support is Support.DOUBLE:
            return self._double_support_hull()
        x_lo, x_hi, y_lo, y_hi = self.support_box()
        return convex_hull(((x_lo, y_lo), (x_hi, y_lo), (x_hi, y_hi), (x_lo, y_hi)))

    def _double_support_hull(self) -> Polygon:
        """The convex hull of both feet's rectangles, kept while the feet stay (they do not
        move in double support)."""
        (lx, ly, _), (rx, ry, _) = self.feet
        key = (lx, ly, rx, ry)
        if key != self._hull_feet:
            self._hull_feet = key
            self._hull_polygon = support_polygon(((lx, ly), (rx, ry)), self._half_l, self._half_w)
        return self._hull_polygon

    # ------------------------------------------------------------------ dynamics
    def advance(
        self, dt_s: float, command: RobotCommand, push_n: tuple[float, float] = (0.0, 0.0)
    ) -> RobotState:
        """Apply ``command`` and ``push_n`` (N, world axes, on the CoM) for one tick of ``dt_s``."""
        if not dt_s > 0.0 or dt_s == math.inf:
            positive("dt_s", dt_s)  # raises, naming it
        if self.fell:
            self.t += dt_s
            return self.state()
        fx, fy = push_n
        if not (math.isfinite(fx) and math.isfinite(fy)):
            raise ValueError(f"push_n must be finite, got {push_n!r}")
        if command.support is not self.support or self.support is not Support.DOUBLE:
            self._transition(command)
        x_lo, x_hi, y_lo, y_hi = self.support_box()
        cx, cy = command.cop_x_m, command.cop_y_m
        if self._hull and self.support is Support.DOUBLE:
            px, py = project(
                self._double_support_hull(),
                cx if math.isfinite(cx) else self.x,
                cy if math.isfinite(cy) else self.y,
            )
        else:
            px = (x_lo if cx < x_lo else x_hi if cx > x_hi else cx) if math.isfinite(cx) else self.x
            py = (y_lo if cy < y_lo else y_hi if cy > y_hi else cy) if math.isfinite(cy) else self.y
        self.cop_x, self.cop_y = px, py
        w, m = self._w, self._m
        x0 = self.x
        self.x, self.vx = x, vx = exact_tick(x0, self.vx, w, dt_s, px, fx, m)
        self.y, self.vy = y, vy = exact_tick(self.y, self.vy, w, dt_s, py, fy, m)
        self.x_stance += x - x0
        self.t += dt_s
        # The fall rule of the module docstring, about the centre of the support.
        cxs, cys = 0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi)
        if (
            abs(dcm(x, vx, w) - cxs) > self._fall_x
            or abs(dcm(y, vy, w) - cys) > self._fall_y
            or math.hypot(x - cxs, y - cys) > self._h
        ):
            self.fell = True
        return self.state()

    def _transition(self, c: RobotCommand) -> None:
        s = self.support
        if s is Support.DOUBLE:
            if c.support is not Support.DOUBLE:
                # Lift-off: the guard S of hybriddyn; the stance frame moves to the stance foot.
                self.support = c.support
                stance = self.feet[0 if c.support is Support.LEFT else 1]
                ell = stance[0] - self.stance_x
                self.x_stance, _, _, _ = discrete_map(self.x_stance, self.vx, 0.0, 0.0, ell)
                self.stance_x = stance[0]
                self.liftoffs += 1
                self._move_swing(c)
            return
        if c.support is Support.DOUBLE and c.swing_z_m <= 0.0:
            swing = self.feet[1 if s is Support.LEFT else 0]
            if math.isfinite(c.swing_x_m) and math.isfinite(c.swing_y_m):
                swing[0], swing[1] = c.swing_x_m, c.swing_y_m
            swing[2] = 0.0
            self.support = Support.DOUBLE
            self.touchdowns += 1
            return
        if c.support is not s and c.support is not Support.DOUBLE:
            raise ValueError(f"cannot switch stance from {s.name} to {c.support.name} in the air")
        self._move_swing(c)

    def _move_swing(self, c: RobotCommand) -> None:
        swing = self.feet[1 if self.support is Support.LEFT else 0]
        if math.isfinite(c.swing_x_m) and math.isfinite(c.swing_y_m) and math.isfinite(c.swing_z_m):
            swing[0], swing[1], swing[2] = c.swing_x_m, c.swing_y_m, max(0.0, c.swing_z_m)
