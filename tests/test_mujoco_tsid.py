"""The task-space inverse-dynamics controller of the full body (``[robot.wbc] controller =
"tsid"``, issue 9 round five): its solution is the robot's own dynamics, recomputed here from
MuJoCo independently, and it holds the stance foot."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("daqp")

from telelocomotion.config import ConfigError  # noqa: E402
from telelocomotion.experiments import validate_config  # noqa: E402
from telelocomotion.ports import RobotCommand, Support  # noqa: E402
from telelocomotion.robots.mujoco.robot import LegMode, MujocoRobot  # noqa: E402


def _robot() -> MujocoRobot:
    _, _, rp = validate_config("step-in-place", {}, "mujoco")  # the default: TSID, CoP task
    assert rp.wbc.controller == "tsid" and rp.wbc.tsid.cop_weight_x > 0.0
    return MujocoRobot(rp)


def _check_tick(r: MujocoRobot, cmd: RobotCommand) -> dict:
    """Advance one 1 ms tick; recompute M, h and the contact Jacobians from MuJoCo on a copy
    of the state the QP saw, and return the residuals of its solution."""
    m = r.model
    before = mujoco.MjData(m)
    mujoco.mj_copyData(before, m, r.data)
    r.advance(0.001, cmd)
    mujoco.mj_forward(m, before)
    qdd, tau = r.qdd_des, r.tau_des
    mfull = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, before, mfull)
    h = before.qfrc_bias - before.qfrc_passive
    jt_f = np.zeros(m.nv)
    jac = np.zeros((3, m.nv))
    for (leg, k), f in r.qp_forces.items():
        gid = r.info.contact_geoms[leg][k]
        pt = before.geom_xpos[gid] - np.array([0.0, 0.0, r.params.geometry.contact_radius_m])
        mujoco.mj_jac(m, before, jac, None, pt, r.info.foot_bodies[leg])
        jt_f += jac.T @ f
    lhs = mfull @ qdd + h - jt_f  # = S^T tau
    out = {"base": np.abs(lhs[:6]).max(), "tau": np.abs(lhs[6:] - tau).max()}
    held = [leg for leg in (0, 1) if r.mode[leg] is not LegMode.SWING]
    acc = []
    for leg in held:  # the sole's linear acceleration: J qdd + Jdot qd = -k_c J qd
        site = r.info.sole_sites[leg]
        jr = np.zeros((3, m.nv))
        jd = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, before, jac, jr, site)
        mujoco.mj_jacDot(m, before, jd, None, before.site_xpos[site], r.info.foot_bodies[leg])
        kc = r.params.wbc.tsid.contact_kd
        acc.append(np.abs(jac @ qdd + jd @ before.qvel + kc * (jac @ before.qvel)).max())
    out["held"] = max(acc) if acc else 0.0
    out["n_held"] = len(held)
    return out


def test_tsid_solution_is_the_robots_own_dynamics_in_double_and_single_support():
    r = _robot()
    s = r.state()
    res = [_check_tick(r, RobotCommand(s.com_x_m, s.com_y_m, Support.DOUBLE)) for _ in range(20)]
    # Then stand on the left foot and lift the right (CoP on the left sole).
    cmd = RobotCommand(s.left.x_m, s.left.y_m, Support.LEFT, s.right.x_m, s.right.y_m, 0.03)
    for _ in range(120):
        res.append(_check_tick(r, cmd))
    assert r.mode[1] is LegMode.SWING and not r.fell and r.qp_failures == 0
    assert {x["n_held"] for x in res} == {1, 2}
    weight = r.params.body.mass_kg * 9.81
    for x in res:
        # M qdd + h = S^T tau + J_c^T f: no force on the floating base but the contacts', and
        # the torques applied are the actuated rows of the same equation.
        assert x["base"] < 1e-6 * weight, x
        assert x["tau"] < 1e-6 * weight, x
        assert x["held"] < 1e-6, x  # the stance soles do not accelerate (m/s^2)


def test_a_tsid_stance_leg_carries_the_robot_in_single_support():
    """In single support the QP's forces carry the weight on the stance foot's points alone,
    and the simulated contact load follows them."""
    r = _robot()
    s = r.state()
    cmd = RobotCommand(s.left.x_m, s.left.y_m, Support.LEFT, s.right.x_m, s.right.y_m, 0.03)
    for _ in range(300):
        s = r.advance(0.001, cmd)
    assert s.support is Support.LEFT and not s.fell
    assert set(r.qp_forces) == {(0, 0), (0, 1)}
    fz = sum(f[2] for f in r.qp_forces.values())
    weight = r.params.body.mass_kg * 9.81
    assert fz == pytest.approx(weight, rel=0.1)
    assert s.left.force_n == pytest.approx(fz, rel=0.1)
    assert s.right.force_n == 0.0


@pytest.mark.parametrize(
    "wbc, key",
    [({"controller": "qp"}, "controller"), ({"tsid": {"swing_kp": -1.0}}, "swing_kp")],
)
def test_a_bad_wbc_setting_is_a_config_error(wbc, key):
    with pytest.raises(ConfigError, match=key):
        validate_config("walk", {"robot": {"wbc": wbc}}, "mujoco")


def test_the_shipped_tsid_config_selects_round_fives_tsid():
    import tomllib
    from pathlib import Path

    cfg = tomllib.loads(Path("examples/fullbody-tsid.toml").read_text())
    _, _, rp = validate_config("walk", cfg, "mujoco")
    assert rp.wbc.controller == "tsid" and rp.wbc.landing_hover_m == 0.0
    assert rp.wbc.tsid.cop_weight_x == rp.wbc.tsid.cop_weight_y == 0.0  # round five's


def test_the_full_body_default_is_the_tsid_with_the_cop_task_and_force_gives_the_class_default():
    from telelocomotion.robots.mujoco.robot import MujocoRobotParams

    _, _, default = validate_config("walk", {}, "mujoco")
    assert default.wbc.controller == "tsid" and default.wbc.landing_hover_m == 0.0
    assert default.wbc.tsid.cop_weight_x == default.wbc.tsid.cop_weight_y == 100.0
    # One setting overridden keeps the rest of the full-body default.
    cfg = {"robot": {"wbc": {"tsid": {"cop_weight_x": 0.0}}}}
    _, _, one = validate_config("walk", cfg, "mujoco")
    assert one.wbc.controller == "tsid" and one.wbc.tsid.cop_weight_x == 0.0
    assert one.wbc.tsid.cop_weight_y == 100.0
    # controller = "force" is the class's own default (round five's force QP, hovering).
    cfg = {"robot": {"wbc": {"controller": "force"}}}
    _, _, force = validate_config("walk", cfg, "mujoco")
    assert force == MujocoRobotParams()
    assert MujocoRobotParams().wbc.controller == "force"


def _tsid_robot(cop_weight: float) -> MujocoRobot:
    wbc = {"controller": "tsid", "landing_hover_m": 0.0}
    wbc["tsid"] = {"cop_weight_x": cop_weight, "cop_weight_y": cop_weight}
    _, _, rp = validate_config("walk", {"robot": {"wbc": wbc}}, "mujoco")
    return MujocoRobot(rp)


def _toe_cop_error_while_swinging(cop_weight: float) -> np.ndarray:
    """Stand on the left foot, the CoP commanded 0.5 m ahead (saturated at the toe less the
    margin), and swing the right foot 0.15 m forward: the measured CoP's x less the clipped
    command, each tick from 20 ms after the swing target jumps."""
    r = _tsid_robot(cop_weight)
    s = r.state()
    st, sw = s.left, s.right
    toe = r.info.contact_geoms[0][0]
    err = []
    for i in range(250):
        fwd = 0.0 if i < 100 else 0.15
        cmd = RobotCommand(st.x_m + 0.5, st.y_m, Support.LEFT, sw.x_m + fwd, sw.y_m, 0.04)
        s = r.advance(0.001, cmd)
        if i >= 120:
            assert s.support is Support.LEFT and not s.fell
            clipped = float(r.data.geom_xpos[toe][0]) - r.params.wbc.cop_margin_m
            err.append(s.cop_x_m - clipped)
    return np.array(err)


def test_the_cop_task_puts_the_ground_force_at_the_commanded_toe_cop_under_a_fast_swing():
    """Without the CoP task the QP tracks only the ground force's line (the CMP), and a swing
    leg swept forward moves the realised CoP back off the toe (12 mm on average here); with
    ``cop_weight_x`` the contact forces' CoP stays at the commanded one (about 3 mm)."""
    free = np.abs(_toe_cop_error_while_swinging(0.0))
    held = np.abs(_toe_cop_error_while_swinging(100.0))
    assert held.mean() < 0.005 and held.max() < 0.01
    assert free.mean() > 0.008 and free.max() > 0.02


def test_the_cop_task_holds_a_double_support_cop_between_the_feet():
    """In double support a CoP commanded 3 cm inside the left foot: the QP's forces and the
    simulated contacts put it there to 0.5 mm on both axes with the task (without it the
    lateral CoP sits 2 to 3 mm off: the angular momentum task's share)."""
    for weight, tol in ((100.0, 5e-4), (0.0, None)):
        r = _tsid_robot(weight)
        s = r.state()
        tx, ty = s.com_x_m + 0.01, s.left.y_m - 0.03
        ey = []
        for i in range(300):
            s = r.advance(0.001, RobotCommand(tx, ty, Support.DOUBLE))
            if i >= 100:
                ey.append(s.cop_y_m - ty)
                if tol is not None:
                    assert abs(s.cop_x_m - tx) < tol
        if tol is not None:
            assert np.abs(ey).max() < tol
        else:
            assert np.abs(ey).mean() > 1e-3


def test_a_negative_cop_weight_is_a_config_error():
    with pytest.raises(ConfigError, match="cop_weight_y"):
        validate_config("walk", {"robot": {"wbc": {"tsid": {"cop_weight_y": -1.0}}}}, "mujoco")


def test_the_shipped_force_config_is_the_class_default():
    import tomllib
    from pathlib import Path

    from telelocomotion.robots.mujoco.robot import MujocoRobotParams

    cfg = tomllib.loads(Path("examples/fullbody-force.toml").read_text())
    _, _, rp = validate_config("walk", cfg, "mujoco")
    assert rp == MujocoRobotParams()


def test_tsid_qp_assembly_is_the_dense_assembly_bit_for_bit(monkeypatch):
    """The robot's QP (:class:`TsidQP`: preallocated arrays, the cost's exact terms added on
    their nonzero entries only) is the dense assembly of :func:`solve_tsid_dense`, bit for bit:
    the same Hessian, gradient and solution, in double and single support."""
    import telelocomotion.robots.mujoco.robot as robot_mod
    from telelocomotion.robots.mujoco import tsid as tsid_mod

    terms: list = []

    class Recording(tsid_mod.TsidQP):  # keeps each term as the dense rows on the whole x
        def _dense(self, rows: int) -> np.ndarray:
            return np.zeros((rows, self.n))

        def reset(self) -> None:
            super().reset()
            terms.clear()

        def add_rows(self, a, b, w) -> None:
            super().add_rows(a, b, w)
            terms.append((a.copy(), np.array(b, dtype=float), w))

        def add_force_sum(self, b) -> None:
            super().add_force_sum(b)
            a = self._dense(3)
            for c in range(3):
                a[c, self.nv + c :: 3] = 1.0
            terms.append((a, np.array(b, dtype=float), self.momentum_w))

        def add_cop(self, d, w) -> None:
            super().add_cop(d, w)
            a = self._dense(1)
            a[0, self.nv + 2 :: 3] = d
            terms.append((a, np.zeros(1), w))

        def add_cop_xy(self, dx, dy, wx, wy) -> None:
            super().add_cop_xy(dx, dy, wx, wy)
            for d, w in ((dx, wx), (dy, wy)):
                a = self._dense(1)
                a[0, self.nv + 2 :: 3] = d
                terms.append((a, np.zeros(1), w))

        def add_joint_targets(self, b, w) -> None:
            super().add_joint_targets(b, w)
            a = self._dense(self.nv - 6)
            a[:, 6 : self.nv] = np.eye(self.nv - 6)
            terms.append((a, np.array(b, dtype=float), w))

        def add_force_rate(self, f_prev) -> None:
            super().add_force_rate(f_prev)
            self.f_prev_seen = f_prev.copy()

    seen = []
    solve = robot_mod.solve_tsid

    def checked(qp, m_full, h, jc, eq_a, eq_b, lo, hi, tau_lim, neg_tau_lim):
        hess, grad = qp.hess.copy(), qp.grad.copy()
        res = solve(qp, m_full, h, jc, eq_a, eq_b, lo, hi, tau_lim, neg_tau_lim)
        t = rp.wbc.tsid
        reg = np.concatenate([np.full(qp.nv, t.qdd_reg), np.full(qp.nf, t.force_reg)])
        f_prev = getattr(qp, "f_prev_seen", np.zeros(qp.nf)) if qp.nf else np.zeros(0)
        ca, cb, cw = (list(x) for x in zip(*terms, strict=True))
        h_ref, g_ref = tsid_mod.dense_cost(qp.nv, ca, cb, cw, reg, f_prev, qp.rate_w)
        ref = tsid_mod.solve_tsid_dense(
            m_full, h, jc, eq_a, eq_b, ca, cb, cw, np.array(lo), np.array(hi),
            rp.wbc.mu, tau_lim, reg, f_prev, qp.rate_w,
        )  # fmt: skip
        assert hess.tobytes() == h_ref.tobytes() and grad.tobytes() == g_ref.tobytes()
        for a, b in ((res.qdd, ref.qdd), (res.forces, ref.forces), (res.tau, ref.tau)):
            assert a.tobytes() == b.tobytes()
        assert res.exitflag == ref.exitflag
        seen.append(qp.nf // 6)
        return res

    monkeypatch.setattr(robot_mod, "TsidQP", Recording)
    monkeypatch.setattr(robot_mod, "solve_tsid", checked)
    _, _, rp = validate_config("step-in-place", {}, "mujoco")
    r = MujocoRobot(rp)  # its settling is checked too
    s = r.state()
    for _ in range(10):
        r.advance(0.001, RobotCommand(s.com_x_m, s.com_y_m, Support.DOUBLE))
    cmd = RobotCommand(s.left.x_m, s.left.y_m, Support.LEFT, s.right.x_m, s.right.y_m, 0.03)
    for _ in range(80):
        r.advance(0.001, cmd)
    assert r.mode[1] is LegMode.SWING and not r.fell
    assert {1, 2} <= set(seen)  # held feet: both, then one
