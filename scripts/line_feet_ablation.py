"""Issue 9, round eight: what the line-foot LIP's double support hid, and the frontal lift check.

Runs an experiment over seeds on the line-foot LIP with the paper's double-support CoP set (the
box spanning both feet), on the line-foot LIP with the CoPs real feet can realise (the convex
hull of both feet, ``[robot] double_support_cop = "hull"``), and on the full body, each with
and without the controller's frontal lift check (``TelelocomotionController._can_lift``), and
prints one markdown row per variant: runs that ended fallen, their seeds, and the mean
distance. Every LIP variant runs with the full body's controller settings
(``robots.mujoco.config.FULL_BODY_CONTROLLER``: the 4 cm capture margin,
``refused_lift_shift_s`` 0.1, and since round eight's second commit ``max_lift_wait_s`` 0.03
and ``plan_lift_cop``; ``docs/reproduction.md``'s first round-eight table was measured before
those two), so the three robots differ only in the plant.

"Without the frontal check" is an ablation, not a runtime option: this script replaces
``_can_lift`` by a function that admits every lift (in its worker processes only); the
sagittal check, the lift wait and every other rule stay.

Usage (from the repository root; the full body needs the ``[mujoco]`` extra)::

    python scripts/line_feet_ablation.py walk --seeds 20 --workers 2
    python scripts/line_feet_ablation.py push-lateral --seeds 20 --variants lip-hull mujoco
"""

from __future__ import annotations

import argparse
import tempfile
from concurrent.futures import ProcessPoolExecutor

import telelocomotion.control.controller as controller
from telelocomotion.experiments.run import run_experiment
from telelocomotion.robots.mujoco.config import FULL_BODY_CONTROLLER

LINE_FEET = {"body": {"foot_width_m": 0.002}}
VARIANTS = {
    "lip-box": ("lip", {"robot": {**LINE_FEET, "double_support_cop": "box"}}),
    "lip-hull": ("lip", {"robot": {**LINE_FEET, "double_support_cop": "hull"}}),
    "mujoco": ("mujoco", {}),
}


def _admit_every_lift(self, r, stance) -> bool:  # the ablation: no frontal refusal
    return True


def _one(job: tuple[str, str, int, bool]) -> tuple[bool, float]:
    experiment, variant, seed, no_frontal = job
    if no_frontal:
        controller.TelelocomotionController._can_lift = _admit_every_lift
    robot, config = VARIANTS[variant]
    if robot == "lip":
        config = {**config, "controller": FULL_BODY_CONTROLLER}
    with tempfile.TemporaryDirectory() as out:
        m = run_experiment(
            experiment, out, seed=seed, config=config, figures=False, robot=robot
        ).metrics
    return bool(m["fell"]), float(m.get("distance_m") or 0.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("experiment")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    args = ap.parse_args()
    print("| robot | frontal lift check | runs that fell | their seeds | mean distance (m) |")
    print("|---|---|---|---|---|")
    for variant in args.variants:
        for no_frontal in (False, True):
            jobs = [(args.experiment, variant, s, no_frontal) for s in range(args.seeds)]
            # A fresh pool per row: the ablation's patch must not leak into the next row.
            with ProcessPoolExecutor(args.workers) as pool:
                res = list(pool.map(_one, jobs))
            fell = [s for s, (f, _) in enumerate(res) if f]
            dist = sum(d for _, d in res) / len(res)
            print(f"| {variant} | {'off' if no_frontal else 'on'} | {len(fell)}/{len(res)} | "
                  f"{', '.join(map(str, fell)) or '-'} | {dist:.2f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
