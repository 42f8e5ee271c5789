"""Ticks per second of the controller with the full-body MuJoCo robot against the LIP loop.

Usage: ``python benchmarks/bench_mujoco.py [--seconds 14] [--repeats 3]``. Runs the same
closed loop (prescribed pilot with a forward lean, the full-body controller parameters, the
device's safety layer, a memory sink) on the LIP plant and on the full-body robot with each
whole-body controller (``[robot.wbc] controller``: the contact-force QP, ``force``, and the
task-space inverse dynamics, ``tsid``), in one process, and prints ticks per second, the
real-time factor and the ratios, then where a full-body tick goes (MuJoCo's step, the QPs, the
rest). Target (issue 9): the 14 s walk in under 3 s of wall time (>= 5x real time) on 2 cores.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from telelocomotion.control.controller import TelelocomotionController
from telelocomotion.experiments import validate_config
from telelocomotion.pilots.prescribed import PrescribedGait, PrescribedPilot
from telelocomotion.robots.lip import RobotPlant
from telelocomotion.robots.mujoco.robot import MujocoRobot
from telelocomotion.sim.runner import Simulation

LEAN = ((2.0, 0.0), (3.0, 0.10), (9.0, 0.10), (10.0, 0.0))


WBC = {
    "mujoco": {"controller": "force"},
    "mujoco-tsid": {},  # --robot mujoco's default: the TSID with the CoP task (round six)
}


def run_once(kind: str, seconds: float) -> tuple[float, Simulation]:
    if kind == "lip":
        _, ctrl, rp = validate_config("walk", {}, "lip")
        robot = RobotPlant(rp)
    else:
        _, ctrl, rp = validate_config("walk", {"robot": {"wbc": WBC[kind]}}, "mujoco")
        robot = MujocoRobot(rp)
    pilot = PrescribedPilot(PrescribedGait(lean_knots=LEAN))
    sim = Simulation(pilot, TelelocomotionController(ctrl), robot)
    gc.disable()
    t0 = time.perf_counter()
    sim.run(seconds)
    wall = time.perf_counter() - t0
    gc.enable()
    return wall, sim


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=14.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    ticks = round(args.seconds / 0.001)
    walls, fell = {}, {}
    for k in ("lip", "mujoco", "mujoco-tsid"):
        runs = [run_once(k, args.seconds) for _ in range(args.repeats)]
        walls[k] = statistics.median(w for w, _ in runs)
        fell[k] = runs[-1][1].robot.state().fell  # the runs are bit-identical: one says for all
    print(f"{'loop':<34}{'wall, s':>9}{'ticks/s':>10}{'x real time':>13}")
    for k, w in walls.items():
        note = "  (the robot fell: ticks after a fall cost less)" if fell[k] else ""
        print(
            f"{k + ' (controller + robot + layer)':<34}{w:>9.2f}{ticks / w:>10.0f}"
            f"{args.seconds / w:>13.1f}{note}"
        )
    print(f"full body (force QP) / LIP wall-time ratio: {walls['mujoco'] / walls['lip']:.1f}")
    print(f"full body (TSID) / LIP wall-time ratio: {walls['mujoco-tsid'] / walls['lip']:.1f}")
    print(f"TSID / force QP wall-time ratio: {walls['mujoco-tsid'] / walls['mujoco']:.2f}")
    # Where a full-body tick goes.
    import cProfile
    import pstats

    for kind in ("mujoco", "mujoco-tsid"):
        prof = cProfile.Profile()
        prof.enable()
        run_once(kind, 2.0)
        prof.disable()
        st = pstats.Stats(prof)
        total = st.total_tt
        rows = {}
        for (_file, _line, name), (_cc, _nc, _tt, ct, _callers) in st.stats.items():
            if name in ("mj_step2", "mj_step1", "solve", "_stance_torques", "_swing_torques",
                        "_tsid_torques", "solve_tsid", "_read_contacts", "step",
                        "safety_step"):  # fmt: skip
                rows[name] = rows.get(name, 0.0) + ct
        print(f"profile of 2 s, {kind} (cumulative, share of the profiled run):")
        for name, ct in sorted(rows.items(), key=lambda kv: -kv[1]):
            print(f"  {name:<18}{ct / 2000 * 1e6:>8.1f} us/tick {100 * ct / total:>5.1f} %")


if __name__ == "__main__":
    main()
