"""Task-space inverse dynamics for the MuJoCo biped (``[robot.wbc] controller = "tsid"``).

One QP a physics step over the joint accelerations and the stance contact forces,
``x = (qdd, f)`` (16 + 3 k variables, k the loaded contact points), the torques eliminated:

- **floating-base dynamics** (equality, 6 rows): ``M_u qdd + h_u = J_{c,u}^T f``, the unactuated
  rows of ``M qdd + h = S^T tau + J_c^T f`` (MuJoCo's ``mj_fullM``, ``qfrc_bias`` less
  ``qfrc_passive``, ``mj_jac`` at the contact points);
- **stance feet held** (equality, 5 rows a foot): the sole's linear acceleration and its angular
  acceleration about the foot's own y and z axes, ``J qdd + Jdot qd = -k_c J qd`` (a line foot
  is free to roll about its toe-heel line, so that row is left out);
- **contacts** (inequalities): the friction pyramid, ``f_min <= f_z <= f_max`` (the load ramps of
  :mod:`.robot`), and the joint torques ``tau = M_a qdd + h_a - J_{c,a}^T f`` within their limits.

Cost, each term a weighted squared residual:

- **linear momentum** (on ``f`` alone, exact): ``sum f = m (a* + g)``, with the horizontal
  ``a*`` the LIP's ``omega^2 (c - p)`` (``LIPeqmain``, ``F_xy = F_z (c - p) / c_z``) for the
  commanded CoP ``p`` clipped to the support, and ``F_z`` from the CoM height PD: the ground
  reaction realises the commanded CoP whatever the swing leg does;
- **centre of pressure** (on ``f``, ``cop_weight``): ``sum_i (p_i - p) f_{z,i} = 0`` with ``p``
  the same clipped CoP, so the ground force acts *at* the commanded CoP and not only along the
  line the LIP's force would take (the CMP at ``p``);
- **centroidal angular momentum** (on ``f``, exact: ``Ldot = sum (p_i - c) x f_i``): ``Ldot =
  -k_L L``, weighted loosely, so a swing leg's momentum is paid by the torso and the other
  limbs rather than by the ground force's direction;
- **torso attitude** (``R qdd_{3:6} = k_p e - k_d omega``), loose near upright and weighted
  more the further the torso is off it (``attitude_soft_rad``);
- **swing foot** (``J qdd + Jdot qd = a_r + k_p (p_r - p) + k_d (v_r - v)`` on the sole's
  position and its pitch and yaw) after the robot's swing reference filter;
- **posture** (joint accelerations toward the nominal stance), weak, and a small regularisation
  and force-rate term.

Solved by daqp; if the torque limits make it infeasible it is solved without them (the
actuators clip). The stance and swing legs get their torques from the same ``qdd, f``:
``tau = M_a qdd + h_a - J_{c,a}^T f``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from telelocomotion._validate import nonnegative

__all__ = ["TsidParams", "TsidQP", "TsidResult", "dense_cost", "solve_tsid", "solve_tsid_dense"]


@dataclass(frozen=True, slots=True)
class TsidParams:
    """Weights and gains of the task-space inverse-dynamics QP (``[robot.wbc.tsid]``)."""

    momentum_weight: float = 1.0
    """Weight on the linear momentum rate's residual, 1/N^2."""
    angular_weight: float = 0.05
    """Weight on the centroidal angular momentum rate's residual, 1/(N m)^2: loose."""
    cop_weight_x: float = 0.0
    """Weight on the contact forces' centre of pressure residual along x,
    ``sum_i (x_i - p_x) f_{z,i}`` against the commanded CoP ``p`` clipped to the support,
    1/(N m)^2 (0: no CoP task on that axis: only the ground force's line is tracked, so the
    CoP may sit anywhere on the support and the difference becomes centroidal angular
    momentum). ``--robot mujoco`` sets 100 on both axes (``FULL_BODY_ROBOT``): over 20 seeds
    the sideways push fell on 1 (12 without), the walk on 11 (9), the push on 0 (0)."""
    cop_weight_y: float = 0.0
    """The same along y (``sum_i (y_i - p_y) f_{z,i}``)."""
    angular_gain: float = 2.0
    """``k_L`` of ``Ldot = -k_L L``, 1/s."""
    attitude_weight: float = 1.0
    """Weight on the torso's angular acceleration residual, s^4/rad^2."""
    attitude_kp: float = 100.0
    """Torso attitude stiffness, 1/s^2."""
    attitude_kd: float = 20.0
    """Torso attitude damping, 1/s."""
    attitude_soft_rad: float = 0.1
    """If > 0, the attitude weight of each axis grows as ``1 + (e / attitude_soft_rad)^2``
    with its error ``e``: the torso absorbs a swing leg's momentum while it is near upright
    and is held harder the further it rolls (0: a constant weight). Measured over 20 seeds
    (with ``landing_hover_m = 0``): 0.1 rad against 0, sideways push 12/20 falls against
    16/20 (its torso rolled 0.3 rad before the falls), walk 9/20 against 8/20; 0.05 rad:
    10/20 and 9/20, within the spread."""
    swing_weight: float = 100.0
    """Weight on the swing foot's acceleration residual, s^4/m^2."""
    swing_kp: float = 1600.0
    """Swing foot stiffness about its reference, 1/s^2."""
    swing_kd: float = 80.0
    """Swing foot damping, 1/s."""
    posture_weight: float = 1e-3
    """Weight on the joints' acceleration toward the nominal stance."""
    posture_kp: float = 50.0
    posture_kd: float = 10.0
    contact_kd: float = 20.0
    """Damping of a held foot's velocity in its contact constraint, 1/s."""
    qdd_reg: float = 1e-6
    force_reg: float = 1e-6
    force_rate_weight: float = 1e-3

    def __post_init__(self) -> None:
        for name in self.__slots__:
            nonnegative(name, getattr(self, name))


@dataclass(slots=True)
class TsidResult:
    qdd: np.ndarray
    forces: np.ndarray
    tau: np.ndarray
    exitflag: int


def dense_cost(
    nv: int,
    cost_a: list[np.ndarray],
    cost_b: list[np.ndarray],
    cost_w: list[float],
    reg: np.ndarray,
    f_prev: np.ndarray,
    rate_w: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The QP's Hessian and gradient, ``sum_i w_i a_i^T a_i`` and ``-sum_i w_i a_i^T b_i`` (in
    that order, after the diagonal ``reg``, then the force rate on ``x_{nv:}``)."""
    n = len(reg)
    nf = n - nv
    hess = np.diag(reg.astype(float))
    grad = np.zeros(n)
    for a, b, w in zip(cost_a, cost_b, cost_w, strict=True):
        hess += w * (a.T @ a)
        grad -= w * (a.T @ b)
    if nf:
        hess[nv:, nv:] += rate_w * np.eye(nf)
        grad[nv:] -= rate_w * f_prev
    return hess, grad


def solve_tsid_dense(
    m_full: np.ndarray,
    h: np.ndarray,
    jc: np.ndarray,
    eq_a: np.ndarray,
    eq_b: np.ndarray,
    cost_a: list[np.ndarray],
    cost_b: list[np.ndarray],
    cost_w: list[float],
    fz_lo: np.ndarray,
    fz_hi: np.ndarray,
    mu: float,
    tau_lim: np.ndarray,
    reg: np.ndarray,
    f_prev: np.ndarray,
    rate_w: float,
) -> TsidResult:
    """The QP of the module docstring, assembled from its parts, every cost term dense: the
    reference that :class:`TsidQP` and :func:`solve_tsid` (the robot's) reproduce bit for bit.

    ``m_full`` (nv x nv), ``h`` (nv: bias less passive forces), ``jc`` (3k x nv, the contact
    points' Jacobians), ``eq_a x = eq_b`` the contact-acceleration rows on ``qdd`` (5 a held
    foot), ``cost_a[i] x ~ cost_b[i]`` weighted ``cost_w[i]`` (each on the whole ``x``),
    ``reg`` the diagonal regularisation (nv + 3k).
    """
    import daqp

    from telelocomotion.robots.mujoco.wbc import _contact_rows

    nv = m_full.shape[0]
    nf = jc.shape[0]
    n = nv + nf
    k = nf // 3
    hess, grad = dense_cost(nv, cost_a, cost_b, cost_w, reg, f_prev, rate_w)
    # Equalities: floating base, then held feet.
    dyn = np.zeros((6, n))
    dyn[:, :nv] = m_full[:6]
    dyn[:, nv:] = -jc[:, :6].T
    rows_eq = [dyn]
    b_eq = [-h[:6]]
    if len(eq_a):
        rows_eq.append(np.hstack([eq_a, np.zeros((len(eq_a), nf))]))
        b_eq.append(eq_b)
    a_eq = np.vstack(rows_eq)
    b_eq_v = np.concatenate(b_eq)
    # Inequalities: contact pyramid and f_z bounds, then torques.
    blocks = [a_eq]
    bu = [b_eq_v]
    bl = [b_eq_v]
    sense = [np.full(len(b_eq_v), 5, dtype=np.intc)]
    if nf:
        c = _contact_rows(k, mu)
        blocks.append(np.hstack([np.zeros((5 * k, nv)), c]))
        cu = np.zeros(5 * k)
        cl = np.full(5 * k, -1e30)
        cu[4::5] = fz_hi
        cl[4::5] = fz_lo
        bu.append(cu)
        bl.append(cl)
        sense.append(np.zeros(5 * k, dtype=np.intc))
    tau_rows = np.hstack([m_full[6:], -jc[:, 6:].T]) if nf else m_full[6:]
    base = [np.vstack(blocks), np.concatenate(bu), np.concatenate(bl), np.concatenate(sense)]
    a_t = np.vstack([base[0], tau_rows])
    bu_t = np.concatenate([base[1], tau_lim - h[6:]])
    bl_t = np.concatenate([base[2], -tau_lim - h[6:]])
    s_t = np.concatenate([base[3], np.zeros(len(tau_lim), dtype=np.intc)])
    x, _, flag, _ = daqp.solve(hess, grad, a_t, bu_t, bl_t, s_t)
    if flag < 1:
        x, _, flag2, _ = daqp.solve(hess, grad, base[0], base[1], base[2], base[3])
        flag = 0 if flag2 >= 1 else flag2
    x = np.asarray(x)
    qdd, f = x[:nv], x[nv:]
    tau = m_full[6:] @ qdd + h[6:] - (jc[:, 6:].T @ f if nf else 0.0)
    return TsidResult(qdd, f, tau, int(flag))


class TsidQP:
    """Preallocated arrays of the QP for one shape (``nv`` joints, ``n_held`` held feet of two
    contact points each: ``nf = 6 n_held`` forces), its cost accumulated term by term.

    The same floating-point operations as :func:`solve_tsid_dense`, in the same order, on every
    entry that is not exactly zero there: the dense terms (:meth:`add_rows`) go through the
    same BLAS routines on arrays of the same shape (``a^T a`` by syrk, ``a^T b`` by gemv, called
    through ``ndarray.dot``, which makes the call numpy's ``@`` makes for these layouts at a
    third of its overhead), and the terms whose products are exact (:meth:`add_force_sum`,
    :meth:`add_cop`, :meth:`add_cop_xy`, :meth:`add_joint_targets`, :meth:`add_force_rate`:
    0/1 rows, one product an entry) add their few nonzero entries only, on Python floats
    (IEEE doubles, no fused operations: the same roundings as numpy's elementwise ufuncs):
    adding an exact ``+-0`` is a no-op (the Hessian and gradient never hold ``-0``), so the QP
    daqp sees is the same, bit for bit, for finite inputs (``tests/test_mujoco_tsid.py`` checks
    it against the dense assembly). The terms go in the dense assembly's order: swing foot,
    linear momentum, CoP (x, then y), angular momentum, attitude, posture, force rate.
    """

    def __init__(
        self, nv: int, n_held: int, mu: float, reg: np.ndarray, momentum_w: float, rate_w: float
    ) -> None:
        import daqp

        from telelocomotion.robots.mujoco.wbc import _contact_rows

        self._daqp = daqp
        self.nv, self.nf = nv, nf = nv, 6 * n_held
        self.n = n = nv + nf
        self.k = k = nf // 3
        self.n_eq = n_eq = 6 + 5 * n_held
        self.momentum_w, self.rate_w = momentum_w, rate_w
        # The constant part of the Hessian: the regularisation, then, on the forces (where no
        # term comes between them), the linear momentum's ``w G_3^T G_3`` (0 or w: I_3 in
        # every 3 x 3 block), the same sums as adding it in its turn.
        g3 = np.zeros((3, nf))
        g3[0, 0::3] = g3[1, 1::3] = g3[2, 2::3] = 1.0
        self.hess0 = np.diag(np.asarray(reg, dtype=float))
        self.hess0[nv:, nv:] += momentum_w * (g3.T @ g3)
        self.hess = self.hess0.copy()
        self.grad = np.zeros(n)
        self._sq = np.empty((n, n))
        self._vec = np.empty(n)
        diag = self.hess.reshape(-1)[:: n + 1]  # views of the Hessian's and gradient's parts
        self._q_diag, self._f_diag = diag[6:nv], diag[nv:]
        self._fz_fz = self.hess[nv + 2 :: 3, nv + 2 :: 3]
        self._grad_q, self._grad_f = self.grad[6:nv], self.grad[nv:]
        # Constraint rows: floating base (6), held feet (5 each), pyramid and f_z (5 a
        # point), torques (nv - 6); the bounds of the first two are set each solve.
        m = n_eq + 5 * k + (nv - 6)
        self.n_base = nb = n_eq + 5 * k
        self.a = np.zeros((m, n))
        self.bu = np.zeros(m)
        self.bl = np.zeros(m)
        self.sense = np.zeros(m, dtype=np.intc)
        self.sense[:n_eq] = 5
        if k:
            self.a[n_eq:nb, nv:] = _contact_rows(k, mu)
            self.bl[n_eq:nb] = -1e30
        self._cu = self.bu[n_eq + 4 : nb : 5]
        self._cl = self.bl[n_eq + 4 : nb : 5]
        # Views of the blocks solve_tsid writes each solve, and of the QP without torque rows.
        a, bu, bl = self.a, self.bu, self.bl
        self._a_base_q, self._a_base_f, self._a_eq = a[:6, :nv], a[:6, nv:], a[6:n_eq, :nv]
        self._a_tau_q, self._a_tau_f = a[nb:, :nv], a[nb:, nv:]
        self._bu_base, self._bu_eq = bu[:6], bu[6:n_eq]
        self._bu_tau, self._bl_tau = bu[nb:], bl[nb:]
        self._bu_all_eq, self._bl_all_eq = bu[:n_eq], bl[:n_eq]
        self._no_tau = (a[:nb], bu[:nb], bl[:nb], self.sense[:nb])

    def reset(self) -> None:
        """Start a tick's cost: its constant part alone."""
        np.copyto(self.hess, self.hess0)
        self.grad[:] = 0.0

    def add_rows(self, a: np.ndarray, b: np.ndarray, w: float) -> None:
        """``w ||a x - b||^2``, ``a`` (r x n) on the whole ``x``: ``a^T a`` and ``a^T b`` (at
        ``w = 1`` the products are not scaled: ``x * 1.0`` is ``x``)."""
        sq, vec = self._sq, self._vec
        a.T.dot(a, sq)
        if w != 1.0:
            sq *= w
        self.hess += sq
        a.T.dot(b, vec)
        if w != 1.0:
            vec *= w
        self.grad -= vec

    # The exact terms below touch a few entries each; they are computed on Python floats
    # (one read and one write of the entries they change, the same IEEE operations in the
    # same order as numpy's elementwise ones), cheaper than numpy on arrays this small.

    def add_force_sum(self, b: Sequence[float]) -> None:
        """``momentum_w ||sum_i f_i - b||^2`` (the linear momentum rate): its gradient (its
        Hessian is in the constant part); in its turn, right after the swing foot's term."""
        mw = self.momentum_w
        mb = (mw * b[0], mw * b[1], mw * b[2])
        g = self._grad_f.tolist()
        self._grad_f[:] = [gi - mb[i % 3] for i, gi in enumerate(g)]

    def add_cop(self, d: np.ndarray, w: float) -> None:
        """``w (sum_i d_i f_{z,i})^2`` (the CoP residual, target 0): ``a^T b = 0``."""
        dd = np.multiply.outer(d, d)
        dd *= w
        self._fz_fz += dd

    def add_cop_xy(self, dx: Sequence[float], dy: Sequence[float], wx: float, wy: float) -> None:
        """:meth:`add_cop` on x (offsets ``dx`` of the points from the CoP, weight ``wx``),
        then on y (``dy``, ``wy``): ``(h + (dx_i dx_j) w_x) + (dy_i dy_j) w_y``."""
        h = self._fz_fz.tolist()
        r = range(len(dx))
        self._fz_fz[:] = [
            [(h[i][j] + dx[i] * dx[j] * wx) + dy[i] * dy[j] * wy for j in r] for i in r
        ]

    def add_joint_targets(self, b: Sequence[float], w: float) -> None:
        """``w ||qdd_{6:} - b||^2`` (posture): the identity on the joints' accelerations."""
        self._q_diag += w
        g = self._grad_q.tolist()
        self._grad_q[:] = [gi - w * bi for gi, bi in zip(g, b, strict=True)]

    def add_force_rate(self, f_prev: np.ndarray) -> None:
        """``rate_w ||f - f_prev||^2``: the last cost term (after all of the others)."""
        if self.nf:
            rw = self.rate_w
            self._f_diag += rw
            g = self._grad_f.tolist()
            self._grad_f[:] = [gi - rw * fi for gi, fi in zip(g, f_prev.tolist(), strict=True)]


def solve_tsid(
    qp: TsidQP,
    m_full: np.ndarray,
    h: np.ndarray,
    jc: np.ndarray,
    eq_a: np.ndarray,
    eq_b: np.ndarray,
    fz_lo: Sequence[float],
    fz_hi: Sequence[float],
    tau_lim: np.ndarray,
    neg_tau_lim: np.ndarray,
) -> TsidResult:
    """The QP of the module docstring on ``qp``'s accumulated cost (the force rate included)
    and the constraints of :func:`solve_tsid_dense` (same arguments, and ``neg_tau_lim =
    -tau_lim``), written into ``qp``'s arrays (through views kept on ``qp``)."""
    nv = qp.nv
    qp._a_base_q[:] = m_full[:6]
    np.negative(jc[:, :6].T, out=qp._a_base_f)
    qp._a_eq[:] = eq_a
    np.negative(h[:6], out=qp._bu_base)
    qp._bu_eq[:] = eq_b
    qp._bl_all_eq[:] = qp._bu_all_eq  # equalities: the lower bounds are the upper
    qp._cu[:] = fz_hi
    qp._cl[:] = fz_lo
    m_act, h_act, jc_act = m_full[6:], h[6:], jc[:, 6:]
    jt_act = jc_act.T
    qp._a_tau_q[:] = m_act
    np.negative(jt_act, out=qp._a_tau_f)
    np.subtract(tau_lim, h_act, out=qp._bu_tau)
    np.subtract(neg_tau_lim, h_act, out=qp._bl_tau)
    solve = qp._daqp.solve
    x, _, flag, _ = solve(qp.hess, qp.grad, qp.a, qp.bu, qp.bl, qp.sense)
    if flag < 1:
        x, _, flag2, _ = solve(qp.hess, qp.grad, *qp._no_tau)
        flag = 0 if flag2 >= 1 else flag2
    x = np.asarray(x)
    qdd, f = x[:nv], x[nv:]
    tau = m_act.dot(qdd) + h_act - (f.dot(jc_act) if qp.nf else 0.0)  # f^T J: the same gemv
    return TsidResult(qdd, f, tau, int(flag))
