"""The full-body robot block (issue 9 item 6): tests that a wrong robot would fail.

Standing drift, friction cones and torque limits at every tick, the reported CoP against the
contact forces recomputed from MuJoCo, landings on the commanded targets, bit-identical reruns,
and the safe hold on a NaN or absurd command.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("daqp")

from telelocomotion.control.controller import TelelocomotionController  # noqa: E402
from telelocomotion.experiments import validate_config  # noqa: E402
from telelocomotion.pilots.prescribed import PrescribedPilot  # noqa: E402
from telelocomotion.ports import RobotCommand, Support  # noqa: E402
from telelocomotion.robots.mujoco.robot import MujocoRobot  # noqa: E402
from telelocomotion.sim.runner import Simulation  # noqa: E402

WBC = {
    "force": {"controller": "force"},
    "tsid": {"controller": "tsid", "landing_hover_m": 0.0},
}
"""The two whole-body controllers (``[robot.wbc]``): the contact-force QP (the class default),
and the task-space inverse dynamics with the landing that descends while it travels (round
five), without round six's CoP task."""


def _params(wbc: str = "force"):
    wbc_table = dict(WBC[wbc])
    if wbc == "tsid":
        wbc_table["tsid"] = {"cop_weight_x": 0.0, "cop_weight_y": 0.0}
    _, ctrl, robot = validate_config("step-in-place", {"robot": {"wbc": wbc_table}}, "mujoco")
    return ctrl, robot


class Recorder:
    """The robot block, with every tick's command, state and contact data kept (a probe)."""

    def __init__(self, robot: MujocoRobot) -> None:
        self.robot = robot
        self.ticks: list[tuple] = []

    def __getattr__(self, name):
        return getattr(self.robot, name)

    def state(self):
        return self.robot.state()

    def advance(self, dt, cmd, push=(0.0, 0.0)):
        st = self.robot.advance(dt, cmd, push)
        r = self.robot
        self.ticks.append(
            (
                cmd,
                st,
                [f.copy() for f in r.qp_forces.values()],
                r.point_forces.copy(),
                r.tau_des.copy(),
                r.data.actuator_force.copy(),
                [int(m) for m in r.mode],
            )
        )
        return st


@pytest.fixture(scope="module", params=list(WBC))
def stepping(request):
    """4 s of the controller stepping the full body after the prescribed pilot (each WBC).

    The controller waits up to the LIP's 0.15 s for a foot's unload here, not the full body's
    0.03 s (``FULL_BODY_CONTROLLER``, round eight): these tests measure the robot (its landing,
    contacts and torques) on the same steps as before. For the same reason the landing target
    is not aimed again while the foot comes down (``predict_landing_delay``, round nine): a
    target moved in the last tens of milliseconds measures the controller, not the robot's
    tracking (the force QP lands 20 mm off such a target). The shipped settings have their own
    test below (``test_the_shipped_lift_wait_lands_every_full_step_within_1_cm``)."""
    ctrl, rp = _params(request.param)
    ctrl = dataclasses.replace(
        ctrl,
        balance=dataclasses.replace(
            ctrl.balance, max_lift_wait_s=0.15, predict_landing_delay=False
        ),
    )
    rec = Recorder(MujocoRobot(rp))
    summary = Simulation(PrescribedPilot(), TelelocomotionController(ctrl), rec).run(4.0)
    return rec, summary


@pytest.mark.parametrize("wbc", list(WBC))
def test_standing_on_its_own_capture_point_drifts_under_5_mm_in_10_s(wbc):
    _, rp = _params(wbc)
    r = MujocoRobot(rp)
    s0 = r.state()
    w = rp.body.omega
    s = s0
    for _ in range(10_000):
        cmd = RobotCommand(
            s.com_x_m + s.com_vx_mps / w, s.com_y_m + s.com_vy_mps / w, Support.DOUBLE
        )
        s = r.advance(0.001, cmd)
    drift = math.hypot(s.com_x_m - s0.com_x_m, s.com_y_m - s0.com_y_m)
    assert not s.fell
    assert drift < 0.005, f"drift {drift * 1000:.2f} mm"
    assert abs(r.com_height_m - rp.body.com_height_m) < 0.002
    assert s.support is Support.DOUBLE and r.rejected_commands == 0


def test_the_controller_steps_it_without_a_fall(stepping):
    rec, summary = stepping
    assert not summary.fell and summary.faults == 0
    assert summary.robot_steps >= 10
    assert rec.robot.qp_failures == 0


def test_forces_inside_friction_cones_and_torques_inside_limits_every_tick(stepping):
    rec, _ = stepping
    mu_qp = rec.robot.params.wbc.mu
    mu_sim = rec.robot.params.geometry.friction
    lim = rec.robot.info.torque_limits
    for _cmd, st, qp, actual, tau, applied, modes in rec.ticks:
        for f in qp:  # the QP's forces: inside the pyramid it assumes, no pulling
            assert f[2] >= -1e-6
            assert abs(f[0]) <= mu_qp * f[2] + 1e-5 and abs(f[1]) <= mu_qp * f[2] + 1e-5
        for f in actual.reshape(-1, 3):  # the simulation's: no pulling, inside its cone
            assert f[2] >= -1e-9
            assert math.hypot(f[0], f[1]) <= math.sqrt(2) * mu_sim * f[2] + 1e-6
        assert np.all(np.abs(applied) <= lim + 1e-9)
        for leg in (0, 1):  # a stance leg's torques are the QP's: inside the limits, unclipped
            if modes[leg] != 2:
                sl = slice(5 * leg, 5 * leg + 5)
                assert np.all(np.abs(tau[sl]) <= lim[sl] + 1e-6), (st.t_s, tau[sl])


@pytest.mark.parametrize("wbc", list(WBC))
def test_reported_cop_is_the_contact_force_cop(wbc):
    """Recompute the contact forces of a step from MuJoCo on a copy, independently."""
    _, rp = _params(wbc)
    r = MujocoRobot(rp)
    m = r.model
    rng = np.random.default_rng(3)
    s = r.state()
    for k in range(300):
        before = mujoco.MjData(m)
        mujoco.mj_copyData(before, m, r.data)
        cop = (s.com_x_m + rng.uniform(-0.02, 0.02), s.com_y_m + rng.uniform(-0.04, 0.04))
        s = r.advance(0.001, RobotCommand(*cop, Support.DOUBLE), (5.0 * math.sin(k / 20), 0.0))
        before.ctrl[:] = r.data.ctrl
        before.xfrc_applied[:] = r.data.xfrc_applied
        mujoco.mj_forward(m, before)
        fz = px = py = 0.0
        buf = np.zeros(6)
        for i in range(before.ncon):
            c = before.contact[i]
            mujoco.mj_contactForce(m, before, i, buf)
            n = c.frame[:3] @ (c.frame.reshape(3, 3).T @ buf[:3])  # normal force
            z = (c.frame.reshape(3, 3).T @ buf[:3])[2]
            assert n > -1e-9
            fz += z
            px += z * c.pos[0]
            py += z * c.pos[1]
        assert s.cop_x_m == pytest.approx(px / fz, abs=1e-9)
        assert s.cop_y_m == pytest.approx(py / fz, abs=1e-9)
        assert s.left.force_n + s.right.force_n == pytest.approx(fz, rel=1e-9)


def test_the_shipped_lift_wait_lands_every_full_step_within_1_cm():
    """The ``stepping`` fixture's run with ``--robot mujoco``'s own controller settings (the
    TSID without its CoP task, as the fixture's): the landings after the first one that ends a
    single support of at least 0.15 s land within 1 cm of their targets, and that first one
    within the 2 cm the fixture's test allows its first landing. A strict xfail in round
    eight (4 cm capture margin: the first lift came early and landed again after 70 ms, and
    the next landing was 22.6 mm off sideways); with round nine's 3 cm margin the first full
    step lands 7.7 mm off and the next eight within 0.1 mm."""
    ctrl, rp = _params("tsid")
    rec = Recorder(MujocoRobot(rp))
    Simulation(PrescribedPilot(), TelelocomotionController(ctrl), rec).run(4.0)
    landings, prev, lift_t = [], None, None
    for cmd, st, *_ in rec.ticks:
        if (
            prev is not None
            and prev[1].support is Support.DOUBLE
            and st.support is not Support.DOUBLE
        ):
            lift_t = st.t_s
        if (
            prev is not None
            and prev[1].support is not Support.DOUBLE
            and st.support is Support.DOUBLE
        ):
            foot = st.foot(prev[1].support.swing)
            full = lift_t is not None and st.t_s - lift_t >= 0.15
            landings.append(
                (full, abs(foot.x_m - prev[0].swing_x_m), abs(foot.y_m - prev[0].swing_y_m))
            )
        prev = (cmd, st)
    first_full = next(i for i, (full, *_) in enumerate(landings) if full)
    # the first full step gets the fixture's first-landing allowance (2 cm for the TSID)
    assert max(landings[first_full][1:]) < 0.02
    assert max(max(ex, ey) for _, ex, ey in landings[first_full + 1 :]) < 0.01


def test_prescribed_stepping_lands_each_foot_within_1_cm_of_its_target(stepping):
    rec, _ = stepping
    landings = []
    prev = None
    for cmd, st, *_ in rec.ticks:
        if (
            prev is not None
            and prev[1].support is not Support.DOUBLE
            and st.support is Support.DOUBLE
        ):
            foot = st.foot(prev[1].support.swing)
            landings.append((foot.x_m - prev[0].swing_x_m, foot.y_m - prev[0].swing_y_m))
        prev = (cmd, st)
    assert len(landings) >= 8
    err = np.abs(np.array(landings))
    # The 1 cm holds for every landing but the first, whose lateral target the
    # controller moves out at the touch-down command (its capture placement) while the foot is
    # already descending: measured 10.2 mm there with the force QP's hovering landing (1.5 cm
    # allowed), 16.7 mm with the TSID's, which descends while it travels (2 cm allowed).
    first = 0.015 if rec.robot.params.wbc.controller == "force" else 0.02
    assert err[0].max() < first, f"first landing error {err[0].max() * 1000:.1f} mm"
    assert err[1:].max() < 0.01, f"largest landing error {err[1:].max() * 1000:.1f} mm"


@pytest.mark.parametrize("wbc", list(WBC))
def test_reruns_are_bit_identical(wbc):
    ctrl, rp = _params(wbc)

    def run():
        sim = Simulation(PrescribedPilot(), TelelocomotionController(ctrl), MujocoRobot(rp))
        sim.run(1.5)
        return sim.sink.array()

    a, b = run(), run()
    assert a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize(
    "cmd",
    [
        RobotCommand(math.nan, 0.0, Support.DOUBLE),
        RobotCommand(0.0, math.inf, Support.DOUBLE),
        RobotCommand(25.0, 0.0, Support.DOUBLE),
        RobotCommand(0.0, 0.0, Support.LEFT, 0.0, -0.05, math.nan),
        RobotCommand(0.0, 0.0, Support.LEFT, 3.0, -0.05, 0.02),
        RobotCommand(0.0, 0.0, Support.RIGHT, 0.0, 0.05, 1.5),
        RobotCommand(0.0, 0.0, 7, 0.0, 0.0, 0.0),  # not a Support
    ],
)
@pytest.mark.parametrize("wbc", list(WBC))
def test_nan_or_absurd_command_gets_the_safe_hold(cmd, wbc):
    _, rp = _params(wbc)
    r = MujocoRobot(rp)
    s0 = r.state()
    for _ in range(200):
        s = r.advance(0.001, cmd)
    assert r.rejected_commands == 200
    assert not s.fell and s.support is Support.DOUBLE
    assert all(math.isfinite(v) for v in (s.com_x_m, s.com_y_m, s.cop_x_m, s.cop_y_m))
    assert math.hypot(s.com_x_m - s0.com_x_m, s.com_y_m - s0.com_y_m) < 0.005
    assert max(s.left.z_m, s.right.z_m) < 0.002  # no foot was lifted


@pytest.mark.parametrize("wbc", list(WBC))
def test_support_is_reported_from_loads_not_from_the_command(wbc):
    """A lift commanded while the foot still carries weight is not reported until it is off."""
    _, rp = _params(wbc)
    r = MujocoRobot(rp)
    s = r.state()
    # Ask to stand on the left with the CoP still between the feet: the right foot is loaded,
    # so the robot first ramps its load out; the report changes only once the load is gone.
    cmd = RobotCommand(s.com_x_m, s.com_y_m, Support.LEFT, s.right.x_m, s.right.y_m, 0.0)
    reported = []
    for _ in range(100):
        s = r.advance(0.001, cmd)
        reported.append((s.support, s.right.force_n))
    first_ssp = next(i for i, (sup, _) in enumerate(reported) if sup is Support.LEFT)
    assert first_ssp > 0  # not on the tick it was commanded
    assert reported[first_ssp - 1][0] is Support.DOUBLE
    assert all(f < rp.contact_off_n for sup, f in reported[first_ssp:] if sup is Support.LEFT)


def _push_estimates(states, tau_s: float, mass_kg: float, omega: float) -> np.ndarray:
    """The LIP push observer's estimates (N, rows ``(F_x, F_y)``) over successive states."""
    from telelocomotion.control.observers import LipPushObserver

    obs, est, out = LipPushObserver(mass_kg, omega, tau_s), (0.0, 0.0), []
    for prev, cur in itertools.pairwise(states):
        est = obs.update(prev, cur, est)
        out.append(est)
    return np.array(out)


def test_the_full_body_push_observer_keeps_a_push_and_damps_its_model_error(stepping):
    """Why ``--robot mujoco`` low-passes the push observer at 0.1 s (``FULL_BODY_CONTROLLER``,
    round nine; the LIP keeps 5 ms). Standing, a 30 N x 0.3 s push is estimated as well with
    0.1 s as with 5 ms by its end (about 25 N: the LIP model's own shortfall on the full body),
    and nothing before it. Stepping with no push, the LIP model's error reads as a push of
    several newtons with 5 ms, which ``HMIforce`` passes to the pilot 3.7 times over; 0.1 s
    cuts it to under a third on both axes."""
    _, lip, _ = validate_config("push", {}, "lip")
    _, ctrl, rp = validate_config("push", {}, "mujoco")
    assert lip.observer_tau_s == pytest.approx(0.005) and ctrl.observer_tau_s == pytest.approx(0.1)
    r, w, m = MujocoRobot(rp), rp.body.omega, rp.body.mass_kg
    states = [r.state()]
    for k in range(1300):
        s = states[-1]
        cmd = RobotCommand(
            s.com_x_m + s.com_vx_mps / w, s.com_y_m + s.com_vy_mps / w, Support.DOUBLE
        )
        states.append(r.advance(0.001, cmd, (30.0, 0.0) if k >= 1000 else (0.0, 0.0)))
    assert not states[-1].fell
    slow, fast = (_push_estimates(states, tau, m, w) for tau in (0.1, 0.005))
    assert np.abs(slow[500:1000]).max() < 0.5
    assert slow[-1, 0] > 20.0 and slow[-1, 0] >= 0.95 * fast[-1, 0]
    rec, _ = stepping
    walked = [st for _c, st, *_ in rec.ticks]
    body = rec.robot.params.body
    slow, fast = (
        _push_estimates(walked, tau, body.mass_kg, body.omega)[1000:] for tau in (0.1, 0.005)
    )
    rms_slow, rms_fast = np.sqrt((slow**2).mean(axis=0)), np.sqrt((fast**2).mean(axis=0))
    assert rms_fast[0] > 2.0 and rms_fast[1] > 2.0  # the model error is there to damp
    assert np.all(rms_slow < rms_fast / 3.0)
