"""The batch engine's ports held to the reference classes, bit for bit, on every tick.

A reference run (``Simulation``: synthetic pilot, ``TelelocomotionController``, the device's
safety layer and ``Supervisor``, ``RobotPlant``) is recorded: the measurement the controller was
given on each tick, the robot command the plant was given, and, through the runner's observer,
the controller's whole state and the plant's whole state on each tick. The measurements and the
pushes are then fed, tick by tick, into the flat-array port (``engines.batch``: compiled when
numba is installed) and every output is demanded equal to the bit (the float64 values compared
as integers: signed zeros and NaNs too):

- every channel of the log's row (``logs.channels.NAMES``: robot state, the controller's logged
  internals, the haptic force before and after the device, its causes, gain and hold), the
  port's row built through the channel spec's own flatten;
- the robot command, every tick;
- the controller's full state (every ``ControllerState`` field, flattened) and the plant's
  full state, every tick;
- the run's counters (holds, restarts, first hold, limited ticks, faults).

These hold because the pilot's inputs are replayed; the closed loop, with the pilot compiled
too, is held to ``Simulation`` the same way in ``tests/test_batch_closed.py``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from telelocomotion.control.controller import TelelocomotionController
from telelocomotion.engines.batch import COMPILED
from telelocomotion.engines.batch import state as st
from telelocomotion.engines.batch.replay import log_rows, replay, rollout, run_batch, stack
from telelocomotion.experiments.registry import PUSHES
from telelocomotion.experiments.run import (
    PilotChoice,
    build_pilot,
    calibrate,
    calibration_params,
    device_config,
    pilot_map_key,
    validate_config,
)
from telelocomotion.logs.channels import INDEX, NAMES
from telelocomotion.ports import FootMeasurement
from telelocomotion.robots.lip import RobotPlant
from telelocomotion.sim.runner import MemorySink, Push, Simulation


class _RecordingPlant:
    """A RobotPlant that records the command of every tick."""

    def __init__(self, plant: RobotPlant) -> None:
        self.plant, self.commands = plant, []

    def reduced_model(self):
        return self.plant.reduced_model()

    def state(self):
        return self.plant.state()

    def advance(self, dt_s, command, push_n=(0.0, 0.0)):
        self.commands.append(tuple(command))
        return self.plant.advance(dt_s, command, push_n)

    @property
    def fell(self):
        return self.plant.fell

    @property
    def liftoffs(self):
        return self.plant.liftoffs

    def metadata(self):
        return self.plant.metadata()


def _faulty(m, i):
    """Measurement faults on chosen ticks: a NaN burst longer than the watchdog (a hold, then a
    restart), one out-of-range tick (the controller's safe reaction, no hold), and the pilot
    off the plates for 50 ms (the step-off rule: a hold)."""
    if 2500 <= i < 2520:
        return m._replace(com_vx_mps=float("nan"))
    if i == 3200:
        return m._replace(com_x_m=5.0)
    if 4000 <= i < 4050:
        return m._replace(left=FootMeasurement(*m.left[:3], 1.0),
                          right=FootMeasurement(*m.right[:3], 1.0))  # fmt: skip
    return m


def reference_run(name, kind="synthetic", seed=0, haptics=True, config=None, faults=False):
    """A reference run built as ``run_experiment`` builds it (pilot, calibrated human model,
    controller, plant, device), recorded tick by tick; and the port's rows for it."""
    config = dict(config or {})
    settings, ctrl_params, robot_params = validate_config(name, config)
    choice = PilotChoice(kind)
    pilot = build_pilot(
        name, choice, settings, seed, config.get("pilot"), None, pilot_map_key(ctrl_params)
    )
    cal = calibrate(name, choice, settings, seed, config.get("pilot"), calibration_params(config))
    ctrl_params = replace(ctrl_params, human=cal.body)
    pushes = (
        [Push(settings.push_start_s, settings.push_duration_s, settings.push_vector_n())]
        if name in PUSHES
        else []
    )
    controller, plant = TelelocomotionController(ctrl_params), RobotPlant(robot_params)
    limits = device_config(config.get("safety"), ctrl_params)
    ro = rollout(controller, plant, limits, haptics)
    meas, ctrl_states, plant_states = [], [], []

    def record_measurement(m, i):
        m = _faulty(m, i) if faults else m
        meas.append(st.measurement_vector(m))
        return m

    def observe(_row):  # after the controller's tick, before the plant's
        ctrl_states.append(st.controller_state_vector(sim.controller.state))
        plant_states.append(st.plant_state_vector(plant))

    recording = _RecordingPlant(plant)
    sim = Simulation(
        pilot, controller, recording, dt_s=settings.dt_s, pushes=pushes, haptics=haptics,
        sink=MemorySink(), safety=limits or False, measurement_filter=record_measurement,
        observer=observe,
    )  # fmt: skip
    summary = sim.run(settings.duration_s)
    return {
        "rollout": ro,
        "meas": np.array(meas),
        "log": sim.sink.array(),
        "commands": np.array(recording.commands, dtype=np.float64),
        "ctrl": np.array(ctrl_states),
        "plant": np.array(plant_states),
        "summary": summary,
        "dt": settings.dt_s,
        "robot_fell": plant.fell,
    }


CASES = {
    # the experiments, default and sampled pilots, haptics on and off
    **{
        f"{name}-{kind}{seed}-haptics-{'on' if hap else 'off'}": (name, kind, seed, hap, {})
        for name in ("walk", "push")
        for kind, seed in (("synthetic", 0), ("sampled", 3))
        for hap in (True, False)
    },
    "walk-sampled7-haptics-on": ("walk", "sampled", 7, True, {}),
    # the step-to-step reference
    "walk-s2s": ("walk", "synthetic", 0, True, {"controller": {"reference": "s2s"}}),
    "push-s2s-sampled3": ("push", "sampled", 3, True, {"controller": {"reference": "s2s"}}),
    "push-s2s-haptics-off": ("push", "synthetic", 0, False, {"controller": {"reference": "s2s"}}),
    # the haptic options: frontal haptics only (the lab's S2S trials), and each off alone
    "walk-s2s-frontal-only": (
        "walk",
        "synthetic",
        0,
        True,
        {"controller": {"reference": "s2s", "sagittal_haptics": False, "virtual_spring": False}},
    ),
    "push-no-sagittal-haptics": (
        "push",
        "synthetic",
        0,
        True,
        {"controller": {"sagittal_haptics": False}},
    ),
    "walk-no-virtual-spring": (
        "walk",
        "synthetic",
        0,
        True,
        {"controller": {"virtual_spring": False}},
    ),
    # the controller's options and the robot's balance rules
    "push-lateral": ("push-lateral", "synthetic", 0, True, {}),
    # (seed 5 was used until the pilot got finite plates: that pilot now steps off them under
    # this push and the device holds the robot after 3 steps; seed 3 keeps stepping, 10 steps)
    "push-lateral-60N-sampled3": (
        "push-lateral",
        "sampled",
        3,
        True,
        {"experiment": {"push_force_n": 60.0}},
    ),
    "push-paper-robot": (
        "push",
        "synthetic",
        0,
        True,
        {"controller": {"balance": {"enabled": False}}},
    ),
    "push-max-ssp": ("push", "sampled", 3, True, {"controller": {"balance": {"max_ssp_s": 0.3}}}),
    "push-passivity-blend": (
        "push",
        "synthetic",
        0,
        True,
        {
            "controller": {
                "passivity_bound_j": 2.0,
                "dcm_surrogate_form": "blend",
                "disturbance_share": 0.5,
            }
        },
    ),
    "push-no-observer": (
        "push",
        "synthetic",
        0,
        True,
        {"controller": {"use_disturbance_estimate": False, "observer_tau_s": 0.0}},
    ),
    "push-ideal-device": ("push", "synthetic", 0, True, {"safety": {"enabled": False}}),
    "push-tight-device": (
        "push",
        "synthetic",
        0,
        True,
        {"safety": {"max_fx_n": 20.0, "slew_fx_nps": 200.0, "max_fy_n": 5.0}},
    ),
    # a fall: the fallen robot's safe reaction and the frozen plant
    "push-fall": ("push", "synthetic", 0, True, {"experiment": {"push_force_n": 400.0}}),
}
FAULT_CASES = ("walk", "push-lateral")


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def assert_bits_equal(got, want, what):
    """Equal to the bit; on failure, say the first tick and column that differ."""
    got, want = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
    assert got.shape == want.shape, what
    diff = _bits(got) != _bits(want)
    if diff.any():
        tick, col = (int(i[0]) for i in np.nonzero(diff.reshape(len(got), -1)))
        pytest.fail(
            f"{what}: first difference at tick {tick}, column {col}: "
            f"{got.reshape(len(got), -1)[tick, col]!r} != {want.reshape(len(got), -1)[tick, col]!r}"
        )
    np.testing.assert_array_equal(got, want)


def check_replay(run):
    ro = run["rollout"].copy()
    push = run["log"][:, [INDEX["robot.push_x_n"], INDEX["robot.push_y_n"]]]
    record = replay(ro, run["meas"], push, run["dt"])
    log = run["log"]
    rows = log_rows(run["meas"], record)
    for i, name in enumerate(NAMES):
        assert_bits_equal(rows[:, i], log[:, i], f"channel {name}")
    assert_bits_equal(record[:, st.OUT_SLICES["cmd"]], run["commands"], "robot command")
    ctrl = record[:, st.OUT_SLICES["ctrl"]]
    for i, name in enumerate(st.CTRL_FIELDS):
        assert_bits_equal(ctrl[:, i], run["ctrl"][:, i], f"controller state {name}")
    plant = record[:, st.OUT_SLICES["plant"]]
    for i, name in enumerate(st.PLANT_FIELDS):
        assert_bits_equal(plant[:, i], run["plant"][:, i], f"plant state {name}")
    s, ss = run["summary"], ro.ss
    assert ss[st.S_HOLD_TICKS] == s.hold_ticks and ss[st.S_RESTARTS] == s.restarts
    assert ss[st.S_LIMITED_TICKS] == s.limited_ticks and ss[st.S_FAULTS] == s.faults
    first = ss[st.S_FIRST_HOLD]
    assert (s.first_hold_s is None and np.isnan(first)) or first == s.first_hold_s
    assert ro.ps[st.P_LIFTOFFS] == s.robot_steps and ro.ps[st.P_FELL] == run["robot_fell"]
    return record


@pytest.mark.parametrize("case", sorted(CASES))
def test_replay_is_bit_identical_to_the_reference_on_every_tick(case):
    name, kind, seed, haptics, config = CASES[case]
    run = reference_run(name, kind, seed, haptics, config)
    record = check_replay(run)
    # each case exercises what it is named for
    ctrl = record[:, st.OUT_SLICES["ctrl"]]
    assert ctrl[-1, st.ROBOT_STEPS] > 5
    if case == "push-fall":
        assert run["robot_fell"] and (ctrl[:, st.FAULT] == 16).any()
    elif "sampled" not in case:
        assert not run["summary"].fell
    if not haptics:
        assert not record[:, st.OUT_SLICES["hap"]].any()
    if "s2s" in case:
        assert ctrl[-1, st.S2S_STEPS] > 5
    hap = record[:, st.OUT_SLICES["cmd_hap"]]
    sagittal = config.get("controller", {}).get("sagittal_haptics", True)
    spring = config.get("controller", {}).get("virtual_spring", True)
    if haptics:  # an option off is zero on every tick, the others are not
        assert hap[:, st.H_BX].any() == sagittal and hap[:, st.H_SX].any() == spring
        assert hap[:, st.H_BY].any()


@pytest.mark.parametrize("name", FAULT_CASES)
def test_replay_is_bit_identical_through_faults_holds_and_restarts(name):
    run = reference_run(name, faults=True)
    check_replay(run)
    s = run["summary"]
    assert s.restarts == 2 and s.hold_ticks > 50 and s.faults >= 1


def test_batch_rollouts_end_where_single_replays_end():
    """N rollouts in parallel (prange) end in the states one replay each reaches: the same
    recorded pilot under different pushes and gains."""
    run = reference_run("push")
    base = run["rollout"]
    rollouts, pushes = [], []
    push = run["log"][:, [INDEX["robot.push_x_n"], INDEX["robot.push_y_n"]]]
    for k in range(6):
        ro = base.copy()
        ro.kp[st.KP_KX] *= 1.0 + 0.1 * k
        rollouts.append(ro)
        pushes.append(push * (1.0 + 0.5 * k))
    batch = stack([r.copy() for r in rollouts])
    run_batch(batch, run["meas"], np.stack(pushes), run["dt"])
    for k, ro in enumerate(rollouts):
        replay(ro, run["meas"], pushes[k], run["dt"])
        for a, b in zip(ro.arrays(), batch.arrays(), strict=True):
            assert_bits_equal(b[k], a, f"rollout {k}")


def test_the_layout_constants_follow_the_field_names():
    """Each controller field's index is its name upper-cased (the port reads ``cs[st.NAME]``);
    the plant's is ``P_`` and an abbreviation, checked by position."""
    for i, name in enumerate(st.CTRL_FIELDS):
        assert getattr(st, name.upper()) == i, name
    assert (st.P_T, st.P_X_STANCE, st.P_ERROR) == (0, st.N_PLANT - 2, st.N_PLANT - 1)
    assert st.PLANT_FIELDS[st.P_X_STANCE] == "x_stance"
    assert sum(n for _, n in st.TICK_OUT) == st.N_OUT


def test_it_runs_compiled_when_numba_is_installed():
    try:
        import numba  # noqa: F401
    except ImportError:
        pytest.skip("numba is not installed: the port runs as plain Python")
    from telelocomotion.engines.batch.loop import replay_one

    assert COMPILED and hasattr(replay_one, "signatures")


def test_the_cache_key_covers_every_module_the_compiled_code_can_read():
    """numba's own cache stamps an entry with its own file only, so an edit to a law kernel
    (or a constant) in another file would leave a stale kernel; here the key hashes every
    ``telelocomotion`` module that importing the batch engine loads, and names the cache
    folder with it."""
    import subprocess
    import sys

    from telelocomotion.engines.batch import _jit

    code = (
        "import sys, telelocomotion.engines.batch.replay, telelocomotion.engines.batch.loop\n"
        "print('\\n'.join(sorted(m.__file__ for n, m in sys.modules.items()\n"
        "      if n.startswith('telelocomotion') and getattr(m, '__file__', None))))"
    )
    loaded = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout.split()
    hashed = {str(p) for p in _jit.dependency_files()}
    assert loaded and not set(loaded) - hashed
    for part in ("laws/lipm.py", "control/controller.py", "robots/lip.py", "safety/device.py"):
        assert any(h.endswith(part) for h in hashed), part
    if _jit.CACHE_DIR is not None:
        assert _jit.CACHE_DIR.name == _jit.SOURCE_KEY[:16]
        from telelocomotion.engines.batch.loop import replay_one

        assert replay_one._cache._impl.locator.get_source_stamp() == _jit.SOURCE_KEY


def test_the_compiled_laws_are_the_kernels_own_code():
    """No law is written twice: each name in ``engines.batch.kernels`` is compiled from the
    law kernel's own code object, and gives its bits."""
    from telelocomotion.engines.batch import kernels

    rng = np.random.default_rng(10)
    for name, k in kernels.KERNELS.items():
        compiled = getattr(kernels, name)
        py = getattr(compiled, "py_func", compiled)
        assert py.__code__ is k.__code__, name
    for name in ("dcm", "exact_tick", "reference_at", "hmi_force", "swing_blend",
                 "step_length_closed_loop", "passive_solution", "lateral_step_target"):  # fmt: skip
        k, c = kernels.KERNELS[name], getattr(kernels, name)
        nargs = k.__code__.co_argcount
        for _ in range(50):
            args = [float(a) for a in rng.uniform(0.05, 2.0, nargs)]
            if name == "lateral_step_target":
                args[3] = 1.0
            assert_bits_equal(np.ravel(c(*args)), np.ravel(k(*args)), name)


def test_the_line_foot_lift_shift_is_refused_with_a_clear_error():
    """BalanceParams.refused_lift_shift_s is a full-body rule the batch engine does not port."""
    from telelocomotion.control.controller import BalanceParams, ControllerParams
    from telelocomotion.engines.batch.state import controller_params

    on = ControllerParams(balance=BalanceParams(refused_lift_shift_s=0.1))
    with pytest.raises(ValueError, match="refused_lift_shift"):
        controller_params(on)
    off = ControllerParams(balance=BalanceParams(enabled=False, refused_lift_shift_s=0.1))
    assert controller_params(off).shape == controller_params(ControllerParams()).shape


def test_the_hull_double_support_cop_is_refused_with_a_clear_error():
    """RobotParams.double_support_cop = "hull" (the CoP in the feet's hull, laws/support.py) is
    a reference-plant option the batch engine does not port; the box, the default, runs."""
    from telelocomotion.robots.lip import RobotParams

    with pytest.raises(ValueError, match=r"does not port RobotParams\.double_support_cop = 'hull'"):
        st.plant_params(RobotPlant(RobotParams(double_support_cop="hull")))
    box = st.plant_params(RobotPlant(RobotParams(double_support_cop="box")))
    assert box.tobytes() == st.plant_params(RobotPlant()).tobytes()
    assert box.shape == (st.N_PLANT_PARAMS,)
