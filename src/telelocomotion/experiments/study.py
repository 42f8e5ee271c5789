"""A multi-seed study of one experiment: every seed's run, who failed in each, mean and SD."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from telelocomotion.config import ConfigError
from telelocomotion.experiments.jobs import ENGINES
from telelocomotion.experiments.registry import STUDY_KEYS
from telelocomotion.experiments.run import PilotChoice, run_experiment

__all__ = ["ENGINES", "fall_outcome", "run_study"]


def fall_outcome(metrics: dict[str, Any]) -> str:
    """Who failed in a run: ``"none"``, ``"robot"``, ``"pilot"`` or ``"pilot-left"``.

    A pilot who falls (its XcoM past its reach) is not the robot's failure, but it is counted;
    so is a pilot who leaves the interface's envelope (its measurements rejected, or the plates
    unloaded, until the device held the robot). When the robot falls too, the first event is
    blamed: a robot that falls first and then drags its pilot down through the haptic channel
    failed (``"robot"``); a robot that falls after its pilot fell or left, copying a fallen
    pilot or held in double support by the device, is counted with its pilot.
    """
    robot, pilot = bool(metrics.get("fell")), bool(metrics.get("pilot_fell"))
    tr = metrics.get("fall_time_s")
    tp = metrics.get("pilot_fall_time_s") if pilot else None
    th = metrics.get("device_first_hold_s")
    if not robot:
        return "pilot" if pilot else ("pilot-left" if th is not None else "none")
    first = min((t, who) for t, who in ((tp, "pilot"), (th, "pilot-left"), (tr, "robot"))
                if t is not None)  # fmt: skip
    return first[1] if tr is not None else "robot"


def _study_run(job: tuple) -> dict[str, Any]:
    name, seed, out_dir, config, haptics, pilot, robot = job
    res = run_experiment(
        name, Path(out_dir) / f"seed-{seed}", seed=seed, config=config, figures=False,
        haptics=haptics, pilot=pilot, robot=robot,
    )  # fmt: skip
    return res.metrics


BATCH_CHUNK = 32
"""Seeds handed to the batch engine at a time (the progress and a Ctrl-C act between them)."""


def _batch_study(name, seeds, out_dir, config, haptics, pilot, take) -> bool:
    """The seeds' runs on the batch engine; True when a Ctrl-C cut the study short."""
    import warnings

    from telelocomotion.engines.batch import COMPILED
    from telelocomotion.experiments.batch_jobs import run_jobs
    from telelocomotion.experiments.jobs import RolloutJob
    from telelocomotion.experiments.outputs import save_metrics

    if not COMPILED:
        warnings.warn(
            "numba is not installed: the batch engine runs as plain Python, far slower than "
            "the reference engine (pip install 'telelocomotion[batch]')",
            RuntimeWarning,
            stacklevel=3,
        )
    jobs = [
        RolloutJob(name, seed, dict(config or {}), haptics, pilot or PilotChoice(), "lip")
        for seed in seeds
    ]
    try:
        for k in range(0, len(jobs), BATCH_CHUNK):
            chunk = jobs[k : k + BATCH_CHUNK]
            for job, metrics in zip(chunk, run_jobs(chunk), strict=True):
                seed_dir = out_dir / f"seed-{job.seed}"
                seed_dir.mkdir(parents=True, exist_ok=True)
                save_metrics(seed_dir / "metrics.json", {name: metrics}, interrupted=False)
                take(job.seed, metrics)
    except KeyboardInterrupt:
        return True
    return False


def run_study(
    name: str,
    seeds: list[int],
    out_dir: str | Path,
    *,
    config: dict[str, Any] | None = None,
    haptics: bool = True,
    pilot: PilotChoice | None = None,
    on_run: Callable[[int, dict[str, Any]], None] | None = None,
    workers: int = 1,
    robot: str = "lip",
    engine: str = "reference",
) -> dict[str, Any]:
    """Run experiment ``name`` once per seed (no figures); summarise mean and SD per metric.

    Each seed's outputs go to ``out_dir/seed-<n>``; the summary to ``out_dir/study.json``.
    Falls are counted by who failed (:func:`fall_outcome`): ``robot_falls`` (the robot fell
    while its pilot stayed up, or fell first), ``pilot_falls`` (the pilot fell first),
    ``pilot_left`` (the pilot left the interface's envelope first), with the seeds of each;
    ``falls`` is every run in which the robot ended fallen. A metric that is
    ``None`` in a run (a push that never re-synchronised) is counted apart and left out of the
    mean. ``workers > 1`` runs seeds in that many processes; every run depends on its seed
    alone, so the summary is the same for any number of workers. A Ctrl-C stops the study: a
    seed it cut short is left out, the summary covers the seeds that finished (``seeds``) and
    says ``interrupted``, with the rest under ``not_run``.

    ``engine``: ``"reference"`` (``run_experiment`` per seed: its MCAP log and ``metrics.json``
    in ``seed-<n>``) or ``"batch"`` (``experiments.batch_jobs.run_jobs``: the LIP plant only, each
    seed's ``metrics.json`` in ``seed-<n>``, no log; ``workers`` must be 1, the rollouts run on
    numba's threads). The summary is the same either way. Without numba the batch engine runs
    as plain Python, slowly, with a warning.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if engine not in ENGINES:
        raise ConfigError(f"unknown engine {engine!r} (choose from {', '.join(ENGINES)})")
    if engine == "batch":
        if robot != "lip":
            raise ConfigError(
                f"the batch engine runs the LIP plant only: --robot {robot} needs "
                "--engine reference"
            )
        if workers != 1:
            raise ConfigError(
                "--workers is the reference engine's; the batch engine runs its rollouts on "
                "numba's threads (NUMBA_NUM_THREADS)"
            )
    jobs = [(name, seed, str(out_dir), config, haptics, pilot, robot) for seed in seeds]
    runs: list[dict[str, Any]] = []
    done: list[int] = []
    interrupted = False

    def take(seed: int, metrics: dict[str, Any]) -> None:
        nonlocal interrupted
        if metrics.get("interrupted"):
            interrupted = True
            return
        runs.append(metrics)
        done.append(seed)
        if on_run is not None:
            on_run(seed, metrics)

    if engine == "batch":
        interrupted = _batch_study(name, seeds, Path(out_dir), config, haptics, pilot, take)
    elif workers == 1:
        for job in jobs:
            take(job[1], _study_run(job))
            if interrupted:
                break
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers) as pool:
            for job, metrics in zip(jobs, pool.map(_study_run, jobs), strict=True):
                take(job[1], metrics)
    outcomes = [fall_outcome(r) for r in runs]
    summary: dict[str, Any] = {
        "experiment": name,
        "seeds": done,
        "interrupted": interrupted,
        "not_run": [s for s in seeds if s not in done],
        "haptics": haptics,
        "pilot": (pilot or PilotChoice()).kind,
        "robot": robot,
        "falls": sum(bool(r["fell"]) for r in runs),
        "fall_seeds": [s for s, r in zip(done, runs, strict=True) if r["fell"]],
        "robot_falls": outcomes.count("robot"),
        "pilot_falls": outcomes.count("pilot"),
        "pilot_left": outcomes.count("pilot-left"),
        "robot_fall_seeds": [s for s, o in zip(done, outcomes, strict=True) if o == "robot"],
        "pilot_fall_seeds": [s for s, o in zip(done, outcomes, strict=True) if o == "pilot"],
        "pilot_left_seeds": [s for s, o in zip(done, outcomes, strict=True) if o == "pilot-left"],
        "metrics": {},
    }
    for key in STUDY_KEYS[name]:
        values = [r.get(key) for r in runs]
        present = np.array([v for v in values if v is not None], dtype=float)
        summary["metrics"][key] = {
            "mean": float(present.mean()) if present.size else None,
            "sd": float(present.std(ddof=1)) if present.size > 1 else None,
            "min": float(present.min()) if present.size else None,
            "max": float(present.max()) if present.size else None,
            "missing": len(values) - int(present.size),
        }
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    (Path(out_dir) / "study.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
