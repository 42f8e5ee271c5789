"""The full-body robot block: ``RobotCommand`` (and a push) in, ``RobotState`` out, like the
LIP plant (:class:`telelocomotion.robot.RobotPlant`), so :class:`~telelocomotion.runner.Simulation`
and the controller take it unchanged.

Each tick the whole-body controller (:mod:`.wbc`) turns the command into joint torques, MuJoCo
advances one 1 ms step (several if the tick is longer), and the state is *estimated* from the
simulation as a robot's estimator would give it, never copied from the command:

- CoM and its velocity: MuJoCo's whole-body centre of mass (``subtree_com``, ``subtree_linvel``);
- feet: the sole centres (between toe and heel contact, at contact height);
- CoP: the centre of pressure of the contact forces of the step just taken;
- support: from the feet's contact loads, with hysteresis (a foot is loaded above
  ``contact_on_n`` and unloaded below ``contact_off_n``): both loaded is double support, one
  is single support on it;
- fall: the CoM below ``fall_com_height_m``, the torso tilted past ``fall_tilt_rad``, no foot
  loaded for ``fall_airborne_s``, or a state that is not finite. Once fallen, the state
  freezes and ``fell`` stays true (as the LIP plant does).

How a command becomes motion (per leg): a leg the command puts in stance stays in stance, or,
swinging, lands (its foot goes to the last swing target with a descent that slows near the
ground, and it becomes a stance leg when its load passes ``contact_on_n``, its load ramped in);
a leg the command puts in swing is unloaded (its load ramped out) and then lifted, its foot
following ``swing_*`` through a critically damped reference filter (no jump at a phase switch).
A ``RobotCommand`` in double support carries a swing target only on its touch-down tick; a
double-support command whose swing target is exactly ``(0, 0)`` keeps the last one.

A command that is not finite or is absurd (a CoP more than ``max_cop_offset_m`` from the CoM, a
swing target more than ``max_swing_offset_m`` from it or above ``max_swing_height_m``) is not
obeyed: the robot holds (double support, CoP on its capture point, a swinging foot put down
where it is) and counts it in ``rejected_commands``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from telelocomotion._records import to_plain
from telelocomotion._validate import positive
from telelocomotion.params import TELLO, Body
from telelocomotion.ports import FootState, ReducedModel, RobotCommand, RobotState, Support
from telelocomotion.robots.mujoco.model import BipedGeometry, build_model
from telelocomotion.robots.mujoco.tsid import TsidQP, solve_tsid
from telelocomotion.robots.mujoco.wbc import (
    WbcParams,
    distribute_forces,
    rotation_error,
    wrench_matrix,
)

__all__ = ["LINE_FOOT_TELLO", "LegMode", "MujocoRobot", "MujocoRobotParams"]

LINE_FOOT_WIDTH_M = 0.002
"""The width a line foot reports (a ``Body`` needs one > 0): 2 mm stands for none."""
LINE_FOOT_TELLO = TELLO.with_(foot_width_m=LINE_FOOT_WIDTH_M)
"""Table I's Tello with line feet: the full body's reduced-order model."""


class LegMode(IntEnum):
    STANCE = 0
    UNLOAD = 1
    """In stance, its load being ramped out before lift-off."""
    SWING = 2


@dataclass(frozen=True, slots=True)
class MujocoRobotParams:
    """The full-body robot block's parameters."""

    body: Body = LINE_FOOT_TELLO
    """The reduced-order body the controller's laws use (``reduced_model``): Table I's mass and
    CoM height, which the model is built to, its 0.06 m foot, and the line feet's width: none
    (toe and heel touch the ground on one line, so no CoP lies inside a foot sideways; Table I's
    0.03 m would let the controller count on 15 mm of lateral CoP the robot does not have)."""
    geometry: BipedGeometry = field(default_factory=BipedGeometry)
    wbc: WbcParams = field(default_factory=WbcParams)
    max_step_m: float = 0.5
    """Longest step the robot can take, m: the saturation of ``steplengtheqfinal`` it reports
    in its reduced model (the lab's 0.5 m, as the LIP plant's)."""
    contact_on_n: float = 10.0
    """A foot counts as loaded once its vertical contact force exceeds this, N."""
    contact_off_n: float = 3.0
    """... and as unloaded once it falls below this, N."""
    contact_debounce_s: float = 0.005
    """A foot's contact state changes only once its load has stayed past the threshold this
    long, s (a contact estimator's debounce: an impact's bounce is not a lift-off)."""
    min_clearance_m: float = 0.003
    """Lowest swing-foot target while the command asks for single support, m (no scuffing)."""
    fall_com_height_m: float = 0.35
    fall_tilt_rad: float = 0.6
    fall_airborne_s: float = 0.1
    settle_s: float = 0.3
    """Standing time simulated before t0, so the robot starts at rest on its contacts."""
    max_cop_offset_m: float = 10.0
    """A commanded CoP further than this from the CoM is absurd, m. Not a saturation: the
    controller's CoP is a request the robot saturates to its support, and its feedback law asks
    for ``K_x / (m omega^2) = 2.75`` m of CoP offset per metre of DCM error at the paper's gain,
    so a robot whose DCM has run 0.4 m ahead is legitimately asked for a CoP over 1 m away.
    (At 1.0 m, the walk of seed 0 had every command from 3.13 s refused once its DCM ran 0.36 m
    ahead: the landing foot was put down where it was, 0.2 m short of the step law's target,
    and the robot fell.)"""
    max_swing_offset_m: float = 0.8
    max_swing_height_m: float = 0.3

    def reduced_model(self) -> ReducedModel:
        """The controller's model of this robot: its own body and step bound."""
        return ReducedModel(self.body, self.max_step_m)

    def __post_init__(self) -> None:
        for name in (
            "max_step_m", "contact_on_n", "fall_com_height_m", "fall_tilt_rad",
            "fall_airborne_s", "max_cop_offset_m", "max_swing_offset_m", "max_swing_height_m",
        ):  # fmt: skip
            positive(name, getattr(self, name))
        if not 0.0 <= self.contact_off_n < self.contact_on_n:
            raise ValueError("contact_off_n must lie in [0, contact_on_n)")
        if (
            abs(self.body.mass_kg - self.geometry.mass_kg) > 1e-9
            or abs(self.body.com_height_m - self.geometry.com_height_m) > 1e-9
        ):
            raise ValueError("body and geometry must agree on mass and CoM height")


_MODEL_CACHE: dict = {}
_NO_FORCES = np.zeros((0, 3))
_NO_FORCES.flags.writeable = False


def _model(g: BipedGeometry):
    if g not in _MODEL_CACHE:
        _MODEL_CACHE[g] = build_model(g)
    return _MODEL_CACHE[g]


def _clip_inside(v: float, lo: float, hi: float, margin: float) -> float:
    """``v`` clipped to ``[lo + margin, hi - margin]`` (the middle if that is empty)."""
    lo, hi = lo + margin, hi - margin
    if lo > hi:
        return 0.5 * (lo + hi)
    return lo if v < lo else hi if v > hi else v


class _TsidBuffers:
    """The TSID QP's arrays for one number of held feet (two contact points each), kept
    between physics steps: its :class:`~.tsid.TsidQP`, the contact Jacobians (and a view of
    each point's three rows, MuJoCo's output), the held feet's constraint rows (a view of
    each foot's five), the cost rows (their zero columns stay zero), and the flat indices
    that put the moment rows of the angular momentum term in place in one scatter.
    """

    def __init__(self, nv: int, n_held: int, w: WbcParams) -> None:
        t = w.tsid
        nf = 6 * n_held
        k = 2 * n_held
        reg = np.concatenate([np.full(nv, t.qdd_reg), np.full(nf, t.force_reg)])
        self.qp = qp = TsidQP(nv, n_held, w.mu, reg, t.momentum_weight, t.force_rate_weight)
        n = qp.n
        self.jc = np.zeros((nf, nv))
        self.jc_rows = [self.jc[3 * i : 3 * i + 3] for i in range(k)]
        self.eq_a = np.zeros((5 * n_held, nv))
        self.eq_b = np.zeros(5 * n_held)
        self.eq_a_rows = [self.eq_a[5 * i : 5 * i + 5] for i in range(n_held)]
        self.adot = np.zeros((5, nv))
        self.acc = np.zeros(5 * n_held)  # Jdot qd and J qd of the held feet's rows
        self.vel = np.zeros(5 * n_held)
        self.swing_a = np.zeros((5, n))
        self.swing_b = np.zeros(5)
        self.ang_a = np.zeros((3, n))
        # The moment rows r x f (wrench_matrix's rows 3-5) on the forces' columns: the flat
        # indices in ang_a of -r_z, -r_x, -r_y, r_y, r_z, r_x of the k points (in that order):
        # entries (0, 3 i + 1), (1, 3 i + 2), (2, 3 i), (0, 3 i + 2), (1, 3 i), (2, 3 i + 1).
        entries = ((0, 1), (1, 2), (2, 0), (0, 2), (1, 0), (2, 1))
        self.moment_dst = np.array(
            [row * n + nv + 3 * i + col for row, col in entries for i in range(k)], dtype=np.intp
        )
        self.att_a = np.zeros((3, n))


class MujocoRobot:
    """The full-body biped behind the LIP plant's ports; see the module docstring."""

    def __init__(
        self,
        params: MujocoRobotParams | None = None,
        *,
        origin_x_m: float = 0.0,
        origin_y_m: float = 0.0,
        t0_s: float = 0.0,
        frame_rate_hz: float | None = None,
    ) -> None:
        """``frame_rate_hz``: keep the posture (``qpos``) at this rate in ``frames`` (a video)."""
        import mujoco

        self._mj = mujoco
        self.params = p = params or MujocoRobotParams()
        self.model, self.info = model, info = _model(p.geometry)
        self.data = d = mujoco.MjData(model)
        self._ik = mujoco.MjData(model)
        g = p.geometry
        self._dt_phys = model.opt.timestep
        self._mass = float(sum(model.body_mass))
        self._grav = -float(model.opt.gravity[2])
        self._h0 = p.body.com_height_m
        w = p.wbc
        self._w = w
        self._weights = np.array(w.wrench_weights, dtype=float)
        self._kp_att = np.array(w.attitude_kp)
        self._kd_att = np.array(w.attitude_kd)
        self._kp_sw = np.array(w.swing_kp)
        self._kd_sw = np.array(w.swing_kd)
        self._tau_max = info.torque_limits
        self._fz_full = 1.5 * self._mass * self._grav
        self._r = g.contact_radius_m
        self._torso = info.torso_body
        # Contact geoms -> (leg, point index 0 toe / 1 heel)
        self._geom_leg = {}
        for leg, pair in enumerate(info.contact_geoms):
            for k, gid in enumerate(pair):
                self._geom_leg[gid] = (leg, k)
        # Per set of held legs: the contact geoms (toe, heel of each, left first), their
        # (leg, toe/heel) keys and their rows 2 leg + toe/heel in the (4, 3) point arrays (a
        # slice: the held legs' points are consecutive rows).
        self._held_sets = {
            legs: (
                np.array([g for leg in legs for g in info.contact_geoms[leg]], dtype=np.intp),
                tuple((leg, k) for leg in legs for k in (0, 1)),
                slice(2 * legs[0], 2 * legs[-1] + 2) if legs else slice(0, 0),
            )
            for legs in ((), (0,), (1,), (0, 1))
        }
        self._hip_jnt = [
            [model.joint(f"{side}_{n}").id for n in ("hip_yaw", "hip_roll", "hip_pitch")]
            for side in ("left", "right")
        ]
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._jacp_dot = np.zeros((3, model.nv))
        self._jacr_dot = np.zeros((3, model.nv))
        self._mfull = np.zeros((model.nv, model.nv))
        self._h = np.zeros(model.nv)
        self._q_nominal = info.qpos0[7:].tolist()
        self._sole_sites = np.array(info.sole_sites, dtype=np.intp)
        self._tsid_bufs: dict[int, _TsidBuffers] = {}
        self._contact_buf = np.zeros((4, 6))  # mj_contactForce's output, a row a contact
        self._neg_tau_max = -self._tau_max
        self._tau_lim98 = 0.98 * self._tau_max
        self._neg_tau_lim98 = -self._tau_lim98
        self.qdd_des = np.zeros(model.nv)
        """Joint accelerations the TSID QP chose in the last step (``controller = "tsid"``)."""
        q0 = info.qpos0.copy()
        q0[0] += origin_x_m
        q0[1] += origin_y_m
        d.qpos[:] = q0
        mujoco.mj_step1(model, d)
        mujoco.mj_subtreeVel(model, d)
        self._subtree_vel_fresh = True
        """``subtree_*`` (``mj_subtreeVel``) are of the current state: set by :meth:`_estimate`,
        cleared by a physics step (the state is not touched between the two, as the estimate's
        CoM and its velocity, which the next step's controller reads, already assume)."""
        # Per-leg control state.
        self.mode = [LegMode.STANCE, LegMode.STANCE]
        self._mode_t = [0.0, 0.0]
        self._swing_w = [0.0, 0.0]  # 0 stance torques, 1 swing torques (before smoothstep)
        self._q_ref = [d.qpos[7 + 5 * i : 12 + 5 * i].copy() for i in range(2)]
        self._qd_ref = [np.zeros(5), np.zeros(5)]
        self._ref_p = [np.zeros(3), np.zeros(3)]
        self._ref_v = [np.zeros(3), np.zeros(3)]
        self._target = [None, None]  # latched landing target (x, y) per leg
        self._unload_from = [0.0, 0.0]
        self._f_prev = np.zeros((4, 3))
        """The last QP's force on each contact point, row ``2 leg + toe/heel`` (0: none)."""
        # Estimated outputs.
        self.loads = [0.0, 0.0]
        self.point_forces = np.zeros((2, 2, 3))
        """World-frame contact force on each (leg, toe/heel) point in the last step, N."""
        self._loaded = [True, True]
        self._flip_s = [0.0, 0.0]
        self._dt_tick = model.opt.timestep
        self.support = Support.DOUBLE
        self.fell = False
        self.liftoffs = 0
        self.touchdowns = 0
        self.rejected_commands = 0
        self.qp_failures = 0
        self.tau_des = np.zeros(10)
        """Joint torques the controller asked for in the last step, before any clipping."""
        self._qp_keys: tuple[tuple[int, int], ...] = ()
        self._qp_f3 = _NO_FORCES
        self._airborne_s = 0.0
        self._last_cmd_ssp = False
        self.t = 0.0
        self._com = d.subtree_com[self._torso].copy()
        self.cop_x, self.cop_y = float(self._com[0]), float(self._com[1])
        # Settle on the contacts before t0.
        mid = 0.5 * (d.site_xpos[info.sole_sites[0]] + d.site_xpos[info.sole_sites[1]])
        hold = RobotCommand(float(mid[0]), float(mid[1]), Support.DOUBLE)
        self._vcom = d.subtree_linvel[self._torso].copy()
        for _ in range(round(p.settle_s / self._dt_phys)):
            self._physics_step(hold, (0.0, 0.0))
            self._estimate()
        self.t = t0_s
        self._estimate()
        self.frames: list[tuple[float, np.ndarray]] = []
        """``(t_s, qpos)`` at ``frame_rate_hz`` (empty without it)."""
        self._frame_dt = (
            None if frame_rate_hz is None else 1.0 / positive("frame_rate_hz", frame_rate_hz)
        )
        self._next_frame = t0_s
        self._keep_frame()

    def _keep_frame(self) -> None:
        if self._frame_dt is not None and self.t >= self._next_frame - 1e-9:
            self.frames.append((self.t, self.data.qpos.copy()))
            self._next_frame += self._frame_dt

    # ------------------------------------------------------------------ outputs
    def reduced_model(self) -> ReducedModel:
        """The controller's model of this robot (``ports.Plant``): its own body and step bound."""
        return self.params.reduced_model()

    def metadata(self) -> dict:
        return {"kind": "mujoco", **to_plain(self.params)}

    def state(self) -> RobotState:
        c0, c1, _ = self._com.tolist()
        v0, v1, _ = self._vcom.tolist()
        sl, sr = self._soles
        return RobotState(
            self.t,
            c0,
            v0,
            c1,
            v1,
            FootState(*sl.tolist(), self.loads[0]),
            FootState(*sr.tolist(), self.loads[1]),
            self.support,
            self.cop_x,
            self.cop_y,
            self.fell,
        )

    @property
    def qp_forces(self) -> dict[tuple[int, int], np.ndarray]:
        """The last QP's force (world, N) on each loaded contact point, by ``(leg, toe/heel)``
        (built when asked: views of the QP's solution)."""
        return dict(zip(self._qp_keys, self._qp_f3, strict=True))

    @property
    def com_height_m(self) -> float:
        return float(self._com[2])

    def torso_tilt_rad(self) -> float:
        zz = float(self.data.xmat[self._torso][8])
        return math.acos(max(-1.0, min(1.0, zz)))

    # ------------------------------------------------------------------ the tick
    def advance(
        self, dt_s: float, command: RobotCommand, push_n: tuple[float, float] = (0.0, 0.0)
    ) -> RobotState:
        """Apply ``command`` and ``push_n`` (N, world axes, through the CoM) for ``dt_s``."""
        if not dt_s > 0.0 or dt_s == math.inf:
            positive("dt_s", dt_s)
        fx, fy = push_n
        if not (math.isfinite(fx) and math.isfinite(fy)):
            raise ValueError(f"push_n must be finite, got {push_n!r}")
        n = max(1, round(dt_s / self._dt_phys))
        if self.fell:
            self.t += dt_s
            return self.state()
        cmd = self._checked(command)
        for _ in range(n):
            self._physics_step(cmd, push_n)
        self.t += dt_s
        self._dt_tick = dt_s
        self._estimate()
        self._fall_check(dt_s)
        self._keep_frame()
        return self.state()

    def _checked(self, c: RobotCommand) -> RobotCommand:
        p = self.params
        com = self._com
        try:
            ok = (
                isinstance(c.support, Support)
                and math.isfinite(c.cop_x_m + c.cop_y_m)
                and math.hypot(c.cop_x_m - com[0], c.cop_y_m - com[1]) <= p.max_cop_offset_m
            )
            if ok and (c.support is not Support.DOUBLE or (c.swing_x_m, c.swing_y_m) != (0, 0)):
                ok = (
                    math.isfinite(c.swing_x_m + c.swing_y_m + c.swing_z_m)
                    and math.hypot(c.swing_x_m - com[0], c.swing_y_m - com[1])
                    <= p.max_swing_offset_m
                    and -0.05 <= c.swing_z_m <= p.max_swing_height_m
                )
        except (TypeError, AttributeError):
            ok = False
        if ok:
            return c
        self.rejected_commands += 1
        w = self.params.body.omega
        xi_x = float(com[0] + self._vcom[0] / w)
        xi_y = float(com[1] + self._vcom[1] / w)
        for leg in (0, 1):  # a swinging foot is put down where it is
            if self.mode[leg] is LegMode.SWING:
                s = self._soles[leg]
                self._target[leg] = (float(s[0]), float(s[1]))
        self._last_cmd_ssp = False
        return RobotCommand(xi_x, xi_y, Support.DOUBLE)

    # ------------------------------------------------------------------ control + physics
    def _physics_step(self, cmd: RobotCommand, push: tuple[float, float]) -> None:
        mj, m, d = self._mj, self.model, self.data
        dt = self._dt_phys
        self._update_modes(cmd, dt)
        com = d.subtree_com[self._torso]
        tau = self._tsid_torques(cmd, com, dt) if self._w.controller == "tsid" else None
        if tau is None:
            tau = self._force_qp_torques(cmd, com, dt)
        self.tau_des = tau
        np.maximum(tau, self._neg_tau_max, out=d.ctrl)  # np.clip(tau, -lim, lim)
        np.minimum(d.ctrl, self._tau_max, out=d.ctrl)
        fx, fy = push
        xf = d.xfrc_applied[self._torso]
        if fx or fy:
            r = com - d.xipos[self._torso]
            xf[0], xf[1], xf[2] = fx, fy, 0.0
            xf[3:6] = np.cross(r, (fx, fy, 0.0))
        elif any(xf.tolist()):
            xf[:] = 0.0
        mj.mj_step2(m, d)
        self._subtree_vel_fresh = False
        self._read_contacts()
        mj.mj_step1(m, d)

    def _force_qp_torques(self, cmd: RobotCommand, com: np.ndarray, dt: float) -> np.ndarray:
        """``controller = "force"``: QP stance legs, IK + PD swing legs, blended at switches."""
        tau = self._stance_torques(cmd, com)
        sw = None
        for leg in (0, 1):
            target = 1.0 if self.mode[leg] is LegMode.SWING else 0.0
            w0 = self._swing_w[leg]
            step = dt / self._w.blend_s
            w1 = min(target, w0 + step) if target > w0 else max(target, w0 - step)
            self._swing_w[leg] = w1
            if w1 > 0.0:
                if sw is None:
                    sw = self._swing_torques(cmd, dt)
                s = w1 * w1 * (3.0 - 2.0 * w1)
                sl = slice(5 * leg, 5 * leg + 5)
                tau[sl] = (1.0 - s) * tau[sl] + s * sw[sl]
        return tau

    def _update_modes(self, cmd: RobotCommand, dt: float) -> None:
        ssp = cmd.support is not Support.DOUBLE
        swing_leg = None if not ssp else (1 if cmd.support is Support.LEFT else 0)
        if ssp:
            self._target[swing_leg] = (cmd.swing_x_m, cmd.swing_y_m)
        elif self._last_cmd_ssp or (cmd.swing_x_m, cmd.swing_y_m) != (0.0, 0.0):
            for leg in (0, 1):
                if self.mode[leg] is LegMode.SWING:
                    self._target[leg] = (cmd.swing_x_m, cmd.swing_y_m)
        self._last_cmd_ssp = ssp
        p = self.params
        for leg in (0, 1):
            self._mode_t[leg] += dt
            mode = self.mode[leg]
            wants_swing = leg == swing_leg
            if wants_swing and self.mode[1 - leg] is LegMode.SWING:
                wants_swing = False  # never both feet in the air: land this one first
            if mode is LegMode.STANCE and wants_swing:
                self.mode[leg] = LegMode.UNLOAD
                self._mode_t[leg] = 0.0
                self._unload_from[leg] = max(self.loads[leg], p.contact_on_n)
            elif mode is LegMode.UNLOAD:
                if not wants_swing:
                    self.mode[leg] = LegMode.STANCE
                    self._mode_t[leg] = self._w.load_ramp_s  # load back in from where it is
                elif (
                    self.loads[leg] < p.contact_off_n
                    or self._mode_t[leg] >= 2.0 * self._w.load_ramp_s
                ):
                    self._lift(leg)
            elif (
                mode is LegMode.SWING
                and not wants_swing
                and self.loads[leg] >= p.contact_on_n
                and self._mode_t[leg] > 0.03
            ):  # touch-down: a stance leg again, its load ramped in
                self.mode[leg] = LegMode.STANCE
                self._mode_t[leg] = 0.0
                self._f_prev[2 * leg : 2 * leg + 2] = 0.0

    def _lift(self, leg: int) -> None:
        d = self.data
        self.mode[leg] = LegMode.SWING
        self._mode_t[leg] = 0.0
        self._q_ref[leg] = d.qpos[7 + 5 * leg : 12 + 5 * leg].copy()
        self._qd_ref[leg] = np.zeros(5)
        self._ref_p[leg] = d.site_xpos[self.info.sole_sites[leg]].copy()
        self._ref_v[leg] = np.zeros(3)

    # ------------------------------------------------------------------ stance (QP)
    def _stance_torques(self, cmd: RobotCommand, com: np.ndarray) -> np.ndarray:
        mj, m, d = self._mj, self.model, self.data
        w = self._w
        info = self.info
        pts, keys, rows, lo, hi = self._contact_points()
        tau = d.qfrc_bias[6:].copy()
        self._qp_keys, self._qp_f3 = (), _NO_FORCES
        if not len(pts):
            return tau
        # CoP: the command's, clipped to the active points' bounding box less the margin (a
        # foot whose CoP sits on its toe or heel rocks about it).
        px = _clip_inside(cmd.cop_x_m, pts[:, 0].min(), pts[:, 0].max(), w.cop_margin_m)
        py = _clip_inside(cmd.cop_y_m, pts[:, 1].min(), pts[:, 1].max(), w.cop_margin_m)
        vz = float(self._vcom[2])  # estimated at the end of the last tick
        cz = max(0.2, float(com[2]))
        fz = self._mass * (self._grav + w.height_kp * (self._h0 - cz) - w.height_kd * vz)
        fz = max(0.3 * self._mass * self._grav, fz)
        w_des = np.array([fz * (com[0] - px) / cz, fz * (com[1] - py) / cz, fz, 0.0, 0.0, 0.0])
        g = wrench_matrix(pts, com)
        # J_c^T rows of the stance joints, and the torque limits on f.
        jt_rows = []
        joints = []
        jacp = self._jacp
        ncol = len(pts)
        jt = np.zeros((10, 3 * ncol))
        for i, ((leg, _), pt) in enumerate(zip(keys, pts, strict=True)):
            mj.mj_jac(m, d, jacp, None, pt, info.foot_bodies[leg])
            jt[5 * leg : 5 * leg + 5, 3 * i : 3 * i + 3] = jacp[:, 6 + 5 * leg : 11 + 5 * leg].T
            if leg not in joints:
                joints.append(leg)
        for leg in joints:
            jt_rows.append(jt[5 * leg : 5 * leg + 5])
        jts = np.vstack(jt_rows)
        # Torso attitude through the stance hips (the torso is the big inertia; a line foot has
        # no roll authority): a hip joint's torque tau_j acts on the torso as -tau_j about its
        # axis, so the moment M on the torso takes tau_j = -axis_j . M, shared by the stance legs.
        rmat = d.xmat[self._torso].reshape(3, 3)
        omega = rmat @ d.qvel[3:6]
        moment = (self._kp_att * rotation_error(rmat) - self._kd_att * omega) / len(joints)
        axes = d.xaxis
        for leg in joints:
            for j in range(3):
                tau[5 * leg + j] -= float(axes[self._hip_jnt[leg][j]] @ moment)
        bias = np.concatenate([tau[5 * leg : 5 * leg + 5] for leg in joints])
        lim = np.concatenate([self._tau_max[5 * leg : 5 * leg + 5] for leg in joints])
        # tau = bias - jt f within +-lim  <=>  bias - lim <= jt f <= bias + lim
        f_prev = self._f_prev[rows].reshape(-1)  # a view, read before the write below
        res = distribute_forces(
            g, w_des, self._weights, np.array(lo), np.array(hi), w.mu, f_prev,
            w.force_rate_weight, w.force_reg, jts, bias - 0.98 * lim, bias + 0.98 * lim,
        )  # fmt: skip
        if res.exitflag < 1:
            self.qp_failures += 1
        f = res.forces
        tau = tau - jt @ f
        self._f_prev[rows] = f3 = f.reshape(-1, 3)
        self._qp_keys, self._qp_f3 = keys, f3
        return tau

    # ------------------------------------------------------------------ TSID (both legs)
    def _contact_points(self):
        """The loaded contact points: positions (k x 3, world, on the ground: the toe and heel
        spheres' lowest points), ``(leg, toe/heel)`` keys, their rows in :attr:`_f_prev`,
        ``f_z`` bounds. The positions come from one gather of ``geom_xpos``."""
        w = self._w
        mode = self.mode
        held_legs = []
        lo, hi = [], []
        for leg in (0, 1):
            m_leg = mode[leg]
            if m_leg is LegMode.SWING:
                continue
            held_legs.append(leg)
            ramp = w.load_ramp_s
            if m_leg is LegMode.UNLOAD:
                cap = self._unload_from[leg] * max(0.0, 1.0 - self._mode_t[leg] / ramp) * 0.5
                f_lo = 0.0
            elif self._mode_t[leg] < ramp:  # newly landed: its load ramps in
                cap = max(self.params.contact_on_n, self._fz_full * self._mode_t[leg] / ramp)
                f_lo = 0.0
            else:
                cap, f_lo = self._fz_full, w.fz_min_n
            f_hi = max(cap, f_lo)
            lo += (f_lo, f_lo)
            hi += (f_hi, f_hi)
        geoms, keys, rows = self._held_sets[tuple(held_legs)]
        pts = self.data.geom_xpos[geoms]  # toe and heel of each held leg (a copy)
        pts[:, 2] -= self._r
        return pts, keys, rows, lo, hi

    def _tsid_buffers(self, n_held: int) -> _TsidBuffers:
        b = self._tsid_bufs.get(n_held)
        if b is None:
            b = self._tsid_bufs[n_held] = _TsidBuffers(self.model.nv, n_held, self._w)
        return b

    def _tsid_torques(self, cmd: RobotCommand, com: np.ndarray, dt: float) -> np.ndarray | None:
        """``controller = "tsid"``: the task-space inverse-dynamics QP of :mod:`.tsid`, both
        legs from one ``(qdd, f)``; ``None`` if daqp fails (the force QP's torques are used).

        Its arrays are kept per number of held feet (:class:`_TsidBuffers`) and the cost is
        accumulated term by term (:class:`~.tsid.TsidQP`): the same floating-point operations
        as assembling every term densely (:func:`~.tsid.solve_tsid_dense`). MuJoCo writes the
        held feet's Jacobians straight into their constraint rows; the arithmetic on 3- and
        5-vectors (swing foot, CoM, torso attitude) is done on Python floats, the same IEEE
        operations in the same order as on the arrays, the elementwise steps of the two held
        feet's rows at once; every matrix product is the numpy (BLAS) product it was."""
        mj, m, d = self._mj, self.model, self.data
        w, t, info = self._w, self._w.tsid, self.info
        mfull = self._mfull
        mj.mj_fullM(m, d, mfull)
        h = np.subtract(d.qfrc_bias, d.qfrc_passive, out=self._h)
        qd = d.qvel
        pts, keys, rows, lo, hi = self._contact_points()
        k = len(pts)
        bufs = self._tsid_bufs.get(k // 2) or self._tsid_buffers(k // 2)
        qp = bufs.qp
        qp.reset()
        bodies = info.foot_bodies
        for jc_i, pt, (leg, _) in zip(bufs.jc_rows, pts, keys, strict=True):
            mj.mj_jac(m, d, jc_i, None, pt, bodies[leg])
        jacr, jrd = self._jacr, self._jacr_dot
        adot, acc, vel = bufs.adot, bufs.acc, bufs.vel
        held = 0
        modes = self.mode
        for leg in (0, 1):
            site = info.sole_sites[leg]
            if modes[leg] is not LegMode.SWING:  # held: linear, and pitch and yaw
                a = bufs.eq_a_rows[held]
                mj.mj_jacSite(m, d, a[:3], jacr, site)
                mj.mj_jacDot(m, d, adot[:3], jrd, d.site_xpos[site], bodies[leg])
                rf = d.xmat[bodies[leg]].reshape(3, 3)
                ry, rz = rf[:, 1], rf[:, 2]
                ry.dot(jacr, a[3])
                rz.dot(jacr, a[4])
                ry.dot(jrd, adot[3])
                rz.dot(jrd, adot[4])
                adot.dot(qd, acc[5 * held : 5 * held + 5])
                a.dot(qd, vel[5 * held : 5 * held + 5])
                held += 1
            else:
                self._tsid_swing_term(qp, bufs, leg, site, cmd, dt)
        if held:  # eq_b = -(Jdot qd) - k_c (J qd), each held foot's five rows
            np.negative(acc, out=acc)
            vel *= t.contact_kd
            np.subtract(acc, vel, out=bufs.eq_b)
        # Linear momentum (on f): the LIP's horizontal force for the clipped CoP, F_z from the
        # height PD (as the force QP's wrench).
        if k:
            c0, c1, c2 = com.tolist()
            xs, ys, zs = zip(*pts.tolist(), strict=True)  # min and max are exact on floats
            px = _clip_inside(cmd.cop_x_m, min(xs), max(xs), w.cop_margin_m)
            py = _clip_inside(cmd.cop_y_m, min(ys), max(ys), w.cop_margin_m)
            vz = float(self._vcom[2])
            cz = max(0.2, c2)
            fz = self._mass * (self._grav + w.height_kp * (self._h0 - cz) - w.height_kd * vz)
            fz = max(0.3 * self._mass * self._grav, fz)
            qp.add_force_sum((fz * (c0 - px) / cz, fz * (c1 - py) / cz, fz))
            wx, wy = t.cop_weight_x, t.cop_weight_y  # the force acts at the commanded CoP
            if wx > 0.0 and wy > 0.0:
                qp.add_cop_xy([x - px for x in xs], [y - py for y in ys], wx, wy)
            else:
                if wx > 0.0:
                    qp.add_cop(pts[:, 0] - px, wx)
                if wy > 0.0:
                    qp.add_cop(pts[:, 1] - py, wy)
            # Centroidal angular momentum: the moment rows of wrench_matrix (r x f), r = p - c,
            # put in place by one scatter (:class:`_TsidBuffers`).
            rx, ry, rz = [x - c0 for x in xs], [y - c1 for y in ys], [z - c2 for z in zs]
            neg = [-v for v in rz] + [-v for v in rx] + [-v for v in ry]
            bufs.ang_a.put(bufs.moment_dst, neg + ry + rz + rx)
            if not self._subtree_vel_fresh:  # else _estimate's, on this very state
                mj.mj_subtreeVel(m, d)
            l0, l1, l2 = d.subtree_angmom[self._torso].tolist()
            g_l = -t.angular_gain
            qp.add_rows(bufs.ang_a, np.array((g_l * l0, g_l * l1, g_l * l2)), t.angular_weight)
        # Torso attitude: world angular acceleration R qdd[3:6] (the free joint's angular
        # velocity is in the body frame, and d/dt (R w_b) = R dw_b). rotation_error's terms.
        xm = d.xmat[self._torso]
        rmat = xm.reshape(3, 3)
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = xm.tolist()
        e0, e1, e2 = 0.5 * (r5 - r7), 0.5 * (r6 - r2), 0.5 * (r1 - r3)
        o0, o1, o2 = rmat.dot(qd[3:6]).tolist()
        kp, kd = t.attitude_kp, t.attitude_kd
        a = bufs.att_a
        soft = t.attitude_soft_rad
        if soft > 0.0:  # held harder the further it is off upright
            q0, q1, q2 = e0 / soft, e1 / soft, e2 / soft
            s0, s1, s2 = (
                math.sqrt(1.0 + q0 * q0), math.sqrt(1.0 + q1 * q1), math.sqrt(1.0 + q2 * q2)
            )  # fmt: skip
            a[:, 3:6] = ((r0 * s0, r1 * s0, r2 * s0), (r3 * s1, r4 * s1, r5 * s1),
                         (r6 * s2, r7 * s2, r8 * s2))  # fmt: skip
            b = ((kp * e0 - kd * o0) * s0, (kp * e1 - kd * o1) * s1, (kp * e2 - kd * o2) * s2)
        else:
            a[:, 3:6] = rmat
            b = (kp * e0 - kd * o0, kp * e1 - kd * o1, kp * e2 - kd * o2)
        qp.add_rows(a, np.array(b), t.attitude_weight)
        # Posture.
        kp, kd = t.posture_kp, t.posture_kd
        qp.add_joint_targets(
            [
                kp * (q0 - q) - kd * v
                for q0, q, v in zip(
                    self._q_nominal, d.qpos[7:].tolist(), qd[6:].tolist(), strict=True
                )
            ],
            t.posture_weight,
        )
        if k:
            qp.add_force_rate(self._f_prev[rows].reshape(-1))  # a view, read before the write
        res = solve_tsid(
            qp, mfull, h, bufs.jc, bufs.eq_a, bufs.eq_b, lo, hi, self._tau_lim98,
            self._neg_tau_lim98,
        )  # fmt: skip
        sw = self._swing_w
        sw[0] = 1.0 if modes[0] is LegMode.SWING else 0.0
        sw[1] = 1.0 if modes[1] is LegMode.SWING else 0.0
        if res.exitflag < 0 or not all(map(math.isfinite, res.tau.tolist())):
            self.qp_failures += 1
            return None
        if res.exitflag < 1:
            self.qp_failures += 1
        f3 = res.forces.reshape(k, 3)
        self._f_prev[rows] = f3
        self._qp_keys, self._qp_f3 = keys, f3
        self.qdd_des = res.qdd
        return res.tau

    def _tsid_swing_term(
        self, qp: TsidQP, bufs: _TsidBuffers, leg: int, site: int, cmd: RobotCommand, dt: float
    ) -> None:
        """The swing foot's cost rows: ``J qdd + Jdot qd = a_r + k_p (p_r - p) + k_d (v_r - v)``
        on the sole's position and its pitch and yaw (rotation_error's y and z), after one step
        of the reference filter."""
        mj, m, d, t = self._mj, self.model, self.data, self._w.tsid
        qd = d.qvel
        jacp, jacr, jpd, jrd = self._jacp, self._jacr, self._jacp_dot, self._jacr_dot
        mj.mj_jacSite(m, d, jacp, jacr, site)
        mj.mj_jacDot(m, d, jpd, jrd, d.site_xpos[site], self.info.foot_bodies[leg])
        v0x, v0y, v0z = self._ref_v[leg].tolist()
        self._advance_reference(leg, cmd, cmd.support is not Support.DOUBLE, dt)
        p0, p1, p2 = self._ref_p[leg].tolist()
        v0, v1, v2 = self._ref_v[leg].tolist()
        s0, s1, s2 = d.site_xpos[site].tolist()
        l0, l1, l2 = jacp.dot(qd).tolist()
        _, w1, w2 = jacr.dot(qd).tolist()
        j0, j1, j2 = jpd.dot(qd).tolist()
        _, k1, k2 = jrd.dot(qd).tolist()
        _, sm1, sm2, sm3, _, _, sm6, _, _ = d.site_xmat[site].tolist()
        ey, ez = 0.5 * (sm6 - sm2), 0.5 * (sm1 - sm3)
        kp, kd = t.swing_kp, t.swing_kd
        bufs.swing_b[:] = (
            (v0 - v0x) / dt + kp * (p0 - s0) + kd * (v0 - l0) - j0,
            (v1 - v0y) / dt + kp * (p1 - s1) + kd * (v1 - l1) - j1,
            (v2 - v0z) / dt + kp * (p2 - s2) + kd * (v2 - l2) - j2,
            kp * ey - kd * w1 - k1,
            kp * ez - kd * w2 - k2,
        )
        a = bufs.swing_a
        a[:3, : m.nv] = jacp
        a[3:, : m.nv] = jacr[1:3]
        qp.add_rows(a, bufs.swing_b, t.swing_weight)

    # ------------------------------------------------------------------ swing (IK + PD)
    def _swing_torques(self, cmd: RobotCommand, dt: float) -> np.ndarray:
        mj, m, d, ik = self._mj, self.model, self.data, self._ik
        w = self._w
        tau = d.qfrc_bias[6:].copy()
        ik.qpos[:] = d.qpos
        legs = [leg for leg in (0, 1) if self._swing_w[leg] > 0.0]
        for leg in legs:
            ik.qpos[7 + 5 * leg : 12 + 5 * leg] = self._q_ref[leg]
        mj.mj_kinematics(m, ik)
        mj.mj_comPos(m, ik)
        ssp = cmd.support is not Support.DOUBLE
        for leg in legs:
            if self.mode[leg] is LegMode.SWING:
                self._advance_reference(leg, cmd, ssp, dt)
                site = self.info.sole_sites[leg]
                mj.mj_jacSite(m, ik, self._jacp, self._jacr, site)
                cols = slice(6 + 5 * leg, 11 + 5 * leg)
                jac = np.vstack([self._jacp[:, cols], self._jacr[1:3, cols]])
                err_p = self._ref_p[leg] - ik.site_xpos[site]
                err_r = rotation_error(ik.site_xmat[site].reshape(3, 3))[1:3]
                e = np.concatenate([err_p, err_r])
                jtj = jac.T @ jac + w.ik_damping * np.eye(5)
                dq = np.linalg.solve(jtj, jac.T @ e)
                nrm = float(np.abs(dq).max())
                if nrm > 0.1:
                    dq *= 0.1 / nrm
                info = self.info
                q = np.clip(
                    self._q_ref[leg] + dq,
                    info.joint_lo[5 * leg : 5 * leg + 5] + 0.01,
                    info.joint_hi[5 * leg : 5 * leg + 5] - 0.01,
                )
                self._q_ref[leg] = q
                v6 = np.concatenate([self._ref_v[leg], np.zeros(2)])
                self._qd_ref[leg] = np.linalg.solve(jtj, jac.T @ v6)
            else:  # a landed leg still blending out of swing: hold its last posture
                self._qd_ref[leg] = np.zeros(5)
            sl = slice(5 * leg, 5 * leg + 5)
            q = d.qpos[7 + 5 * leg : 12 + 5 * leg]
            qd = d.qvel[6 + 5 * leg : 11 + 5 * leg]
            tau[sl] += self._kp_sw * (self._q_ref[leg] - q) + self._kd_sw * (self._qd_ref[leg] - qd)
        return tau

    def _advance_reference(self, leg: int, cmd: RobotCommand, ssp: bool, dt: float) -> None:
        """One step of the swing foot's critically damped reference filter toward the swing
        target (or, landing, down onto it). Its 3-vectors in Python floats: the same IEEE
        operations, in the same order, as on the arrays."""
        w = self._w
        tgt = self._target[leg]
        p, v = self._ref_p[leg], self._ref_v[leg]
        px, py, pz = p.tolist()
        vx, vy, vz = v.tolist()
        if tgt is None:
            tgt = (px, py)
        commanded = cmd.support.swing
        if ssp and commanded is not None and int(commanded) == leg:
            wz = max(cmd.swing_z_m, self.params.min_clearance_m)
        else:  # landing: stay clear of the ground until the foot is over its target, then
            # drive it down through the ground until the contact carries load (touch-down)
            dist = math.hypot(tgt[0] - px, tgt[1] - py)
            z = min(w.landing_hover_m, dist, max(pz, w.landing_clearance_m)) - 0.003
            wz = z if z > 0.002 else -w.landing_depth_m
        om = w.swing_omega
        k_p, k_d = om * om, 2.0 * om
        vx += (k_p * (tgt[0] - px) - k_d * vx) * dt
        vy += (k_p * (tgt[1] - py) - k_d * vy) * dt
        vz += (k_p * (wz - pz) - k_d * vz) * dt
        vmin = -(w.landing_speed_mps + w.landing_gain * max(0.0, pz))
        if vz < vmin:
            vz = vmin
        v[:] = (vx, vy, vz)
        p[:] = (px + vx * dt, py + vy * dt, pz + vz * dt)

    # ------------------------------------------------------------------ estimation
    def _read_contacts(self) -> None:
        """Each foot-floor contact's force (``mj_contactForce``, contact frame) turned into the
        world by one stacked product with the contact frames (``frame^T f``, per contact the
        same BLAS product as one at a time), summed per point in contact order (on Python
        floats, from zero, as ``+=`` on a zeroed array); the feet's loads; the CoP."""
        mj, m, d = self._mj, self.model, self.data
        gl = self._geom_leg
        floor = self.info.floor_geom
        con = d.contact  # the fields of all contacts at once (one wrapper each, not per contact)
        buf = self._contact_buf
        if len(buf) < d.ncon:
            buf = self._contact_buf = np.zeros((d.ncon, 6))
        sel, rows = [], []
        for i, (g1, g2) in enumerate(zip(con.geom1.tolist(), con.geom2.tolist(), strict=True)):
            if g1 == floor and g2 in gl:
                leg, k = gl[g2]
                mj.mj_contactForce(m, d, i, buf[len(sel)])
                sel.append(i)
                rows.append(2 * leg + k)
        point = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        fz_sum = px = py = 0.0
        if sel:
            c = len(sel)
            frames = con.frame.reshape(-1, 3, 3)
            pos = con.pos
            if c < len(frames):
                frames, pos = frames[sel], pos[sel]
            f = np.matmul(frames.transpose(0, 2, 1), buf[:c, :3, None])[:, :, 0]
            for r, (fx, fy, fz), (x, y, _) in zip(rows, f.tolist(), pos.tolist(), strict=True):
                p = point[r]
                p[0] += fx
                p[1] += fy
                p[2] += fz
                fz_sum += fz
                px += fz * x
                py += fz * y
        self.point_forces[:] = (point[:2], point[2:])
        # A foot's load: its two points' f_z, one sum (as .sum(); neither is ever -0).
        self.loads = [point[0][2] + point[1][2], point[2][2] + point[3][2]]
        if fz_sum > 1e-6:
            self.cop_x, self.cop_y = np.float64(px / fz_sum), np.float64(py / fz_sum)

    def _estimate(self) -> None:
        mj, m, d = self._mj, self.model, self.data
        mj.mj_subtreeVel(m, d)
        self._subtree_vel_fresh = True  # until the next physics step
        self._com = d.subtree_com[self._torso].copy()
        self._vcom = d.subtree_linvel[self._torso].copy()
        soles = d.site_xpos[self._sole_sites]  # both soles, one gather (a copy)
        self._soles = (soles[0], soles[1])
        p = self.params
        for leg in (0, 1):
            load = self.loads[leg]
            flip = load < p.contact_off_n if self._loaded[leg] else load > p.contact_on_n
            self._flip_s[leg] = self._flip_s[leg] + self._dt_tick if flip else 0.0
            if flip and self._flip_s[leg] >= p.contact_debounce_s - 1e-9:
                self._loaded[leg] = not self._loaded[leg]
                self._flip_s[leg] = 0.0
        left, right = self._loaded
        old = self.support
        if left and right:
            new = Support.DOUBLE
        elif left:
            new = Support.LEFT
        elif right:
            new = Support.RIGHT
        else:
            new = old
        if new is not old:
            if old is Support.DOUBLE:
                self.liftoffs += 1
            elif new is Support.DOUBLE:
                self.touchdowns += 1
        self.support = new

    def _fall_check(self, dt: float) -> None:
        p = self.params
        self._airborne_s = 0.0 if any(self._loaded) else self._airborne_s + dt
        c = self._com
        if (
            not all(map(math.isfinite, self.data.qpos.tolist()))
            or c[2] < p.fall_com_height_m
            or self.torso_tilt_rad() > p.fall_tilt_rad
            or self._airborne_s > p.fall_airborne_s
        ):
            self.fell = True
