"""The ``telelocomotion`` command: run the paper's experiments, redraw figures, export logs.

Every user error (unknown experiment or key, malformed TOML, unwritable folder, corrupt log,
a missing optional extra) ends in a one-line ``error: ...`` and exit code 2, never a traceback.
Ctrl-C during ``run`` exits 130 after writing what was recorded (``interrupted: true``). Help
is plain text (no Rich markup), and every message that carries user text is escaped, so a
``[plots]`` or a path with brackets prints as written.
"""

from __future__ import annotations

import csv
import importlib
import math
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from telelocomotion import HUMAN, TELLO, __version__
from telelocomotion.laws.similarity import Quantity, scale

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Human whole-body dynamic telelocomotion of bipedal robots (ICRA 2023).",
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
console = Console()
err = Console(stderr=True)


def _fail(message: str) -> None:
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def _fail_input(e: Exception, plain: tuple[type[Exception], ...] | None = None) -> None:
    """The one-line ``error:`` for bad input a command caught: an error of the ``plain`` kinds
    (a configuration error; ``run`` adds a log's) as it reads, another bad value as a bad
    parameter, an OS error with its file."""
    from telelocomotion.config import ConfigError

    if isinstance(e, OSError):
        _fail(f"{e.filename or ''}: {e.strerror or e}")
    if isinstance(e, plain or (ConfigError,)):
        _fail(str(e))
    _fail(f"bad parameter: {e}")


def _warn(message: str) -> None:
    err.print(f"warning: {escape(message)}", highlight=False, soft_wrap=True)


def _say(text: str) -> None:
    """Print user-derived text (paths) as written."""
    console.print(text, markup=False, highlight=False, soft_wrap=True)


EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C (128 + SIGINT), as shells use."""

_EXTRAS = {"plots": "matplotlib", "parquet": "pyarrow", "mujoco": "mujoco,daqp"}


def _require_extra(extra: str, alternative: str = "") -> None:
    """Fail before any work if the optional extra ``extra`` is not installed."""
    for module in _EXTRAS[extra].split(","):
        try:
            importlib.import_module(module)
        except ImportError:
            hint = f"pip install 'telelocomotion[{extra}]'"
            if alternative:
                hint += f", {alternative}"
            _fail(f"{module} is not installed (the '{extra}' extra): {hint}")


def _check_seed(seed: int, where: str = "--seed") -> int:
    from telelocomotion.config import ConfigError

    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError(f"{where} must be an integer, got {seed!r}")
    if seed < 0:
        raise ConfigError(f"{where} must be >= 0, got {seed}")
    return seed


def _check_duration(duration: float | None) -> None:
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        _fail(f"--duration must be > 0 s, got {duration:g}")


def _check_out(out_dir: Path, overwrite: bool) -> None:
    """Refuse to mix with an earlier run's outputs in ``out_dir``, or clear them (--overwrite)."""
    from telelocomotion.experiments import clear_outputs, earlier_outputs

    found = earlier_outputs(out_dir)
    if not found:
        return
    if not overwrite:
        _fail(
            f"{out_dir} already holds an earlier run ({', '.join(f.name for f in found[:3])}"
            f"{', ...' if len(found) > 3 else ''}): choose another --out, or pass --overwrite "
            "to replace it"
        )
    clear_outputs(out_dir)
    _warn(f"--overwrite: removed {len(found)} files of an earlier run from {out_dir}")


def _set_reference(cfg: dict, reference: str | None) -> None:
    """``--reference`` overrides ``[controller] reference`` (ControllerParams checks it)."""
    from telelocomotion.config import ConfigError
    from telelocomotion.control.controller import REFERENCES

    if reference is None:
        return
    if reference not in REFERENCES:
        raise ConfigError(f"--reference must be one of {', '.join(REFERENCES)}, got {reference!r}")
    table = cfg.setdefault("controller", {})
    if not isinstance(table, dict):
        raise ConfigError(f"controller must be a table, got {type(table).__name__}")
    table["reference"] = reference


def _load_script(path: Path):
    from telelocomotion.config import ConfigError
    from telelocomotion.pilots.synthetic import IntentScript

    if not path.is_file():
        raise ConfigError(f"intent script not found: {path}")
    try:  # ValueError covers malformed TOML and non-UTF-8 text too
        return IntentScript.load(path)
    except (ValueError, OSError, csv.Error) as e:
        raise ConfigError(f"bad intent script {path}: {e}") from None


def _version(value: bool) -> None:
    if value:
        console.print(f"telelocomotion {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Human whole-body dynamic telelocomotion of bipedal robots."""


@app.command()
def params() -> None:
    """Print the paper's body parameters (Table paramtable) and the derived scales."""
    table = Table(title="Reduced-order model parameters (Table paramtable)")
    table.add_column("parameter")
    for body in (HUMAN, TELLO):
        table.add_column(body.name, justify="right")
    table.add_column("ratio", justify="right")
    rows = [
        ("mass (kg)", "mass_kg"),
        ("CoM height (m)", "com_height_m"),
        ("natural frequency (1/s)", "omega"),
        ("foot length (m)", "foot_length_m"),
        ("foot width (m)", "foot_width_m"),
    ]
    for label, attr in rows:
        h, r = getattr(HUMAN, attr), getattr(TELLO, attr)
        table.add_row(label, f"{h:.2f}", f"{r:.2f}", f"{h / r:.2f}")
    console.print(table)
    push = scale(30.0, Quantity.FORCE, frm=TELLO, to=HUMAN)
    console.print(f"A 30 N push on {TELLO.name} is {push:.1f} N on the {HUMAN.name} pilot.")


@app.command()
def run(
    experiment: str = typer.Argument(..., help="step-in-place, walk, push or all"),
    out: Path | None = typer.Option(None, "--out", help="Output folder (default: runs/<new>)"),
    seed: int | None = typer.Option(None, "--seed", help="Seed of the pilot (default 0)"),
    config: Path | None = typer.Option(None, "--config", help="TOML file of overrides"),
    no_figures: bool = typer.Option(False, "--no-figures", help="Skip the figures"),
    no_haptics: bool = typer.Option(False, "--no-haptics", help="No force to the pilot"),
    pilot: str = typer.Option(
        "synthetic", "--pilot", help="synthetic, sampled, prescribed, or a .csv/.mcap log"
    ),
    script: Path | None = typer.Option(
        None, "--script", help="Intent script (.toml/.csv) for a synthetic or sampled pilot"
    ),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an earlier run's outputs in --out"
    ),
    reference: str | None = typer.Option(
        None, "--reference", help="Walking reference: hwr (the paper's) or s2s (the follow-up's)"
    ),
    view: bool = typer.Option(
        False, "--view", help="Watch it in the browser, at real time; Ctrl-C ends the replay"
    ),
    view_port: int = typer.Option(8080, "--view-port", help="Port of the view on 127.0.0.1"),
    robot: str = typer.Option(
        "lip", "--robot", help="lip (the paper's reduced-order plant) or mujoco (the full body)"
    ),
    video: bool = typer.Option(
        False, "--video", help="With --robot mujoco: render the run to <experiment>.gif"
    ),
) -> None:
    """Run the paper's experiments in simulation and write metrics, logs and figures."""
    from telelocomotion.config import ConfigError, load_toml
    from telelocomotion.experiments import (
        EXPERIMENTS,
        PilotChoice,
        run_experiment,
        save_metrics,
        validate_config,
    )
    from telelocomotion.logs.mcap import LogError

    names = list(EXPERIMENTS) if experiment == "all" else [experiment]
    results: list = []
    done: dict[str, dict] = {}  # metrics as soon as each experiment has them
    out_dir: Path | None = None
    interrupted = False
    live = None  # the live view of --view

    def save(interrupted: bool) -> None:
        if out_dir is None or not out_dir.is_dir():
            return
        save_metrics(
            out_dir / "metrics.json",
            done,
            interrupted=interrupted,
            not_run=[n for n in names if n not in done],
        )

    def record(name: str, metrics: dict) -> None:
        done[name] = metrics
        save(bool(metrics.get("interrupted")))

    try:
        if experiment != "all" and experiment not in EXPERIMENTS:
            raise ConfigError(
                f"unknown experiment {experiment!r} (choose from {', '.join(EXPERIMENTS)}, all)"
            )
        cfg = load_toml(config) if config is not None else {}
        if seed is None:
            seed = _check_seed(cfg.get("seed", 0), "seed")
        _check_seed(seed)
        cfg.pop("seed", None)
        _set_reference(cfg, reference)
        choice = PilotChoice.parse(pilot)
        intent = _load_script(script) if script is not None else None
        if intent is not None and choice.kind not in ("synthetic", "sampled"):
            raise ConfigError(f"--script needs a synthetic or sampled --pilot, not {pilot}")
        for name in names:
            validate_config(name, cfg, robot)
        if robot == "mujoco":
            if video:
                from telelocomotion.robots.mujoco.video import choose_gl

                choose_gl()
            _require_extra("mujoco")
        if video and robot != "mujoco":
            raise ConfigError("--video needs --robot mujoco (the LIP plant has no body to draw)")
        if not no_figures or video:
            _require_extra("plots", "or run with --no-figures" if not video else "")
        out_dir = out or Path("runs") / time.strftime(f"%Y%m%d-%H%M%S-{experiment}-s{seed}")
        _check_out(out_dir, overwrite)
        live = _start_view(names[0], cfg, view_port) if view else None
        for name in names:
            with Progress(
                TextColumn(f"[bold]{name:<14}"),
                BarColumn(),
                TextColumn("{task.completed:>5.1f}/{task.total:.1f} s simulated"),
                TimeElapsedColumn(),
                console=console,
                transient=False,
            ) as bar:
                from telelocomotion.experiments import experiment_settings

                total = experiment_settings(name, cfg.get("experiment")).duration_s
                task = bar.add_task(name, total=total)
                result = run_experiment(
                    name,
                    out_dir,
                    seed=seed,
                    config=cfg,
                    figures=not no_figures,
                    haptics=not no_haptics,
                    pilot=choice,
                    progress=lambda t, task=task: bar.update(task, completed=t),
                    write_metrics=False,
                    script=intent,
                    on_metrics=lambda m, name=name: record(name, m),
                    observer=live.observer if live else None,
                    robot=robot,
                    video=video,
                )
                if not result.interrupted:
                    bar.update(task, completed=total)
            results.append(result)
            for w in result.warnings:
                _warn(w)
            save(result.interrupted)
            if result.interrupted:
                interrupted = True
                break
    except KeyboardInterrupt:
        interrupted = True
        save(True)
    except ImportError as e:
        _fail(f"{e.name or e} is not installed: pip install 'telelocomotion[plots]'")
    except (ValueError, OSError) as e:
        _fail_input(e, plain=(ConfigError, LogError))
    if results:
        _comparison_table([(r.name, r.metrics) for r in results])
    if interrupted:
        if live is not None:
            live.close()
        where = ""
        if results and results[-1].metrics.get("interrupted"):
            r = results[-1]
            where = f" during {r.name} at {r.metrics['duration_s']:.2f} s simulated (log kept)"
        if out_dir is not None and (out_dir / "metrics.json").is_file():
            saved = f"{out_dir / 'metrics.json'} says interrupted: true"
        else:
            saved = "nothing was written"
        err.print(f"interrupted{escape(where)}; {escape(saved)}", highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_INTERRUPTED)
    _say(f"outputs in {out_dir}: metrics.json, *.mcap" +
         ("" if no_figures else ", figures (PNG, PDF)"))  # fmt: skip
    if live is not None:
        _linger(live, results[-1].log_path if results else None)


def _start_view(name: str, cfg: dict, port: int):
    """The live view of ``run --view``: its process started, its URL printed."""
    from telelocomotion.experiments import validate_config
    from telelocomotion.logs.channels import NAMES
    from telelocomotion.view.live import LiveView

    _, ctrl_params, _ = validate_config(name, cfg)
    meta = {"experiment": name, "controller": ctrl_params.as_dict()}
    try:
        live = LiveView(NAMES, meta, port=port, pace=1.0)
        url = live.start()
    except ImportError as e:
        _fail(str(e))
    except (RuntimeError, OSError) as e:
        _fail(f"cannot start the view on port {port}: {e}")
    console.print(f"view at [bold]{url}[/] (the run goes at real time)")
    return live


def _linger(live, log_path) -> None:
    """After ``run --view``: the page replays the last log until Ctrl-C."""
    try:
        if log_path is not None:
            live.replay(str(log_path))
            console.print(f"the view replays {log_path}; Ctrl-C to quit")
        live.wait()
    except KeyboardInterrupt:
        pass
    finally:
        live.close()


NOT_LIKE_FOR_LIKE = {
    ("step-in-place", "duration_s"): "the paper's 6 s is the stepping alone, this the whole run",
    ("walk", "walking_steps"): "touch-downs above 0.05 m/s, not the paper's count",
}
"""Rows whose paper figure is not measured the same way (docs/reproduction.md explains)."""


def _comparison_table(items: list[tuple[str, dict]]) -> None:
    """The run's figures beside the paper's, one row per metric, for ``(name, metrics)``."""
    from telelocomotion.experiments import PAPER

    table = Table(title="This run against the paper (section resultsexp)")
    for col in ("experiment", "metric", "paper", "this run"):
        table.add_column(col, justify="left" if col in ("experiment", "metric") else "right")
    rows = {
        "step-in-place": ["duration_s", "robot_steps", "rms_velocity_mps", "dcm_sync_rmse", "fell"],
        "walk": ["distance_m", "walking_steps", "robot_steps", "top_speed_mps", "final_speed_mps",
                 "step_time_error_mean_ms", "step_time_error_sd_ms", "fell"],
        "push": ["hmi_force_peak_n", "resync_step", "robot_steps", "fell"],
        "push-lateral": ["hmi_force_y_peak_n", "pilot_lateral_excursion_m",
                         "robot_lateral_dcm_peak_m", "own_steps", "fell"],
        "walk-speed": ["speed_error_max_mps", "speed_error_rms_mps",
                       "top_speed_mps", "final_speed_mps", "robot_steps", "fell"],
        "walk-backward": ["distance_m", "top_backward_speed_mps", "walking_steps",
                          "final_speed_mps", "robot_steps", "fell"],
    }  # fmt: skip
    marked = False
    for name, metrics in items:
        if name == "walk-speed":
            for seg in metrics.get("speed_segments") or []:
                table.add_row(escape(name), f"speed {seg['target_mps']:.2f} m/s: mean",
                              _fmt(seg["target_mps"]), _fmt(seg["mean_mps"]))  # fmt: skip
        for key in [*rows.get(name, []), "controller_faults"]:
            paper = _fmt(PAPER[name].get(key, ""))
            if (name, key) in NOT_LIKE_FOR_LIKE:
                paper, marked = f"{paper} *", True
            this = _fmt(metrics.get(key))
            if metrics.get("interrupted") and key != "fell":
                this += " (cut)"
            table.add_row(escape(name), key, paper, this)
    console.print(table)
    if marked:
        notes = "; ".join(
            f"{n} {k}: {why}" for (n, k), why in NOT_LIKE_FOR_LIKE.items()
            if any(n == name for name, _ in items)
        )  # fmt: skip
        _say(f"* not like for like ({notes}); see docs/reproduction.md")
    if any(m.get("interrupted") for _, m in items):
        _say("(cut): the simulation was interrupted; the figure covers the time that ran")


def _seeds(seeds: list[int]) -> str:
    """A study's seeds for its table's range column: ``seeds 3, 8`` (at most 8 named)."""
    if not seeds:
        return ""
    named = ", ".join(str(k) for k in seeds[:8])
    return f"seeds {named}" + (f" +{len(seeds) - 8}" if len(seeds) > 8 else "")


def _fmt(v) -> str:
    if v is None:
        return "-"
    if v == "":
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def _check_engine(engine: str, robot: str, workers: int) -> None:
    """``study --engine``: known, the LIP plant only for ``batch``; a warning without numba."""
    from telelocomotion.config import ConfigError
    from telelocomotion.experiments.jobs import ENGINES

    if engine not in ENGINES:
        raise ConfigError(f"--engine must be {' or '.join(ENGINES)}, got {engine!r}")
    if engine != "batch":
        return
    if robot != "lip":
        raise ConfigError(
            f"--engine batch runs the LIP plant only; --robot {robot} needs --engine reference"
        )
    if workers != 1:
        raise ConfigError(
            "--workers is the reference engine's; --engine batch runs its rollouts on numba's "
            "threads (NUMBA_NUM_THREADS)"
        )
    from telelocomotion.engines.batch import COMPILED

    if not COMPILED:
        err.print(
            "warning: numba is not installed; --engine batch runs as plain Python, far slower "
            "than --engine reference (pip install 'telelocomotion[batch]')",
            highlight=False, soft_wrap=True,
        )  # fmt: skip
        import warnings

        # said once, here: not again as run_study's RuntimeWarning
        warnings.filterwarnings("ignore", "numba is not installed", RuntimeWarning)


@app.command()
def study(
    experiment: str = typer.Argument(..., help="step-in-place, walk, push or all"),
    seeds: int = typer.Option(20, "--seeds", help="How many seeds (0 .. N-1)"),
    out: Path | None = typer.Option(None, "--out", help="Output folder (default: runs/<new>)"),
    config: Path | None = typer.Option(None, "--config", help="TOML file of overrides"),
    no_haptics: bool = typer.Option(False, "--no-haptics", help="No force to the pilot"),
    pilot: str = typer.Option("synthetic", "--pilot", help="synthetic, sampled or prescribed"),
    workers: int = typer.Option(1, "--workers", help="Processes to run seeds in (same result)"),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an earlier study's outputs in --out"
    ),
    reference: str | None = typer.Option(
        None, "--reference", help="Walking reference: hwr (the paper's) or s2s (the follow-up's)"
    ),
    robot: str = typer.Option(
        "lip", "--robot", help="lip (the paper's reduced-order plant) or mujoco (the full body)"
    ),
    engine: str = typer.Option(
        "reference",
        "--engine",
        help="reference (the readable blocks) or batch (compiled, LIP only; same study.json)",
    ),
) -> None:
    """Run an experiment over many seeds and summarise each metric as mean +- SD."""
    from telelocomotion.config import ConfigError, load_toml
    from telelocomotion.experiments import EXPERIMENTS, PilotChoice, run_study, validate_config

    names = list(EXPERIMENTS) if experiment == "all" else [experiment]
    try:
        if experiment != "all" and experiment not in EXPERIMENTS:
            raise ConfigError(
                f"unknown experiment {experiment!r} (choose from {', '.join(EXPERIMENTS)}, all)"
            )
        if seeds < 1:
            raise ConfigError(f"--seeds must be >= 1, got {seeds}")
        if workers < 1:
            raise ConfigError(f"--workers must be >= 1, got {workers}")
        _check_engine(engine, robot, workers)
        cfg = load_toml(config) if config is not None else {}
        cfg.pop("seed", None)
        _set_reference(cfg, reference)
        choice = PilotChoice.parse(pilot)
        if choice.kind == "replay":
            raise ConfigError("a study needs a synthetic pilot: a replayed log has no seed")
        for name in names:
            validate_config(name, cfg, robot)
        if robot == "mujoco":
            _require_extra("mujoco")
        out_dir = out or Path("runs") / time.strftime(f"%Y%m%d-%H%M%S-study-{experiment}")
        _check_out(out_dir, overwrite)
        summaries = []
        for name in names:
            with Progress(
                TextColumn(f"[bold]{name:<14}"), BarColumn(),
                TextColumn("{task.completed}/{task.total} seeds"), TimeElapsedColumn(),
                console=console,
            ) as bar:  # fmt: skip
                task = bar.add_task(name, total=seeds)
                summaries.append(
                    run_study(
                        name,
                        list(range(seeds)),
                        out_dir / name,
                        config=cfg,
                        haptics=not no_haptics,
                        pilot=choice,
                        on_run=lambda _s, _m, task=task: bar.advance(task),
                        workers=workers,
                        robot=robot,
                        engine=engine,
                    )
                )
            if summaries[-1]["interrupted"]:
                break
    except KeyboardInterrupt:
        err.print("interrupted", highlight=False)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except (ValueError, OSError) as e:
        _fail_input(e)
    from telelocomotion.experiments import PAPER

    interrupted = any(s["interrupted"] for s in summaries)
    done = min((len(s["seeds"]) for s in summaries), default=0)
    table = Table(title=f"{done if interrupted else seeds} seeds: mean +- SD (min .. max)")
    for col in ("experiment", "metric", "paper", "mean +- SD", "range"):
        table.add_column(col, justify="left" if col in ("experiment", "metric") else "right")
    for s in summaries:
        n = len(s["seeds"])
        table.add_row(s["experiment"], "runs ended fallen", "0", f"{s['falls']}/{n}",
                      _seeds(s["fall_seeds"]))  # fmt: skip
        table.add_row(s["experiment"], "robot fell first", "0", f"{s['robot_falls']}/{n}",
                      _seeds(s["robot_fall_seeds"]))  # fmt: skip
        table.add_row(s["experiment"], "pilot fell", "", f"{s['pilot_falls']}/{n}",
                      _seeds(s["pilot_fall_seeds"]))  # fmt: skip
        table.add_row(s["experiment"], "pilot left envelope", "", f"{s['pilot_left']}/{n}",
                      _seeds(s["pilot_left_seeds"]))  # fmt: skip
        for key, m in s["metrics"].items():
            if m["mean"] is None:
                table.add_row(s["experiment"], key, _fmt(PAPER[s["experiment"]].get(key, "")),
                              "-", f"missing {m['missing']}")  # fmt: skip
                continue
            sd = "" if m["sd"] is None else f" +- {m['sd']:.3f}"
            miss = f", missing {m['missing']}" if m["missing"] else ""
            paper = _fmt(PAPER[s["experiment"]].get(key, ""))
            span = f"{m['min']:.3f} .. {m['max']:.3f}{miss}"
            table.add_row(s["experiment"], key, paper, f"{m['mean']:.3f}{sd}", span)
    console.print(table)
    _say(f"summaries in {out_dir}/<experiment>/study.json")
    if interrupted:
        err.print("interrupted: the summaries cover the seeds that finished (study.json says "
                  "interrupted: true)", highlight=False, soft_wrap=True)  # fmt: skip
        raise typer.Exit(EXIT_INTERRUPTED)


@app.command()
def sweep(
    spec_path: Path = typer.Argument(..., metavar="SPEC.toml", help="The sweep's spec (TOML)"),
    out: Path = typer.Option(..., "--out", help="Output folder (results.parquet, figures)"),
    engine: str = typer.Option("reference", "--engine", help="reference or batch"),
    backend: str = typer.Option("serial", "--backend", help="serial, process or ray"),
    workers: int = typer.Option(1, "--workers", help="Processes, or a local Ray cluster's CPUs"),
    address: str | None = typer.Option(
        None, "--address", help="A Ray cluster's address (ray.init(address=...))"
    ),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an earlier sweep in --out (default: resume it)"
    ),
    no_figures: bool = typer.Option(False, "--no-figures", help="Only the table and summary"),
) -> None:
    """Run one experiment over a grid or random design; one row per rollout in results.parquet.

    The spec names the experiment, the seeds (or sampled pilots), and a [grid] or [random]
    design over dotted configuration keys and haptics, push_phase, push_direction
    (examples/sweeps/). Running the same spec into the same --out again resumes it.
    """
    from telelocomotion.experiments.backends import check_choice
    from telelocomotion.experiments.sweep import run_sweep
    from telelocomotion.experiments.sweep_spec import load_spec

    _require_extra("parquet")
    if not no_figures:
        _require_extra("plots", "or pass --no-figures")
    try:
        spec = load_spec(spec_path)
        check_choice(engine, backend, workers, address)
        if spec.robot == "mujoco":
            _require_extra("mujoco")
        n = len(spec.rollouts())
        with Progress(
            TextColumn("[bold]sweep"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
            TimeElapsedColumn(), console=console,
        ) as bar:  # fmt: skip
            task = bar.add_task("sweep", total=n)
            result = run_sweep(
                spec, out, engine=engine, backend=backend, workers=workers, address=address,
                figures=not no_figures, overwrite=overwrite,
                on_rows=lambda done, _n: bar.update(task, completed=done),
            )  # fmt: skip
    except (ValueError, OSError) as e:
        _fail_input(e)
    s = result.summary
    _say(f"{s['done']}/{s['rollouts']} rollouts: {s['robot_falls']} robot falls, "
         f"{s['pilot_falls']} pilot falls, {s['pilot_left']} pilots left; "
         f"{s['elapsed_s']:.1f} s")  # fmt: skip
    _say(str(out / "results.parquet"))
    for p in result.figures:
        _say(str(p))
    if result.interrupted:
        err.print(f"interrupted: results.parquet holds the {s['done']} rollouts done; run the "
                  "same command again to resume", highlight=False, soft_wrap=True)  # fmt: skip
        raise typer.Exit(EXIT_INTERRUPTED)


@app.command()
def plot(
    log: Path = typer.Argument(..., help="An MCAP log of `telelocomotion run` or `serve`"),
    out: Path | None = typer.Option(None, "--out", help="Folder for the figures (default: beside)"),
) -> None:
    """Redraw an experiment's figure from its log alone."""
    from telelocomotion.logs.mcap import LogError, read_log

    _require_extra("plots")
    try:
        data = read_log(log)
        meta = data.metadata
        experiment = meta.get("experiment")
        columns = data.columns
        from telelocomotion.runtime.servelog import is_serve_log, serve_view

        if is_serve_log(meta):  # no experiment: the one the run looks like (servelog)
            columns, experiment = serve_view(columns, meta)
        if experiment is None:
            raise LogError(f"{log} has no experiment in its metadata")
        from telelocomotion.analysis.figures import save_figures
        from telelocomotion.experiments import METRIC_NAME

        push = None
        pushes = meta.get("pushes") or []
        if pushes:
            push = (pushes[0]["start_s"], pushes[0]["start_s"] + pushes[0]["duration_s"])
        paths = save_figures(
            columns, meta, METRIC_NAME.get(experiment, experiment), out or log.parent, push
        )
    except LogError as e:
        _fail(str(e))
    except (ValueError, KeyError, TypeError) as e:
        _fail(f"cannot plot {log}: {e}")
    except OSError as e:
        _fail(f"{e.filename or log}: {e.strerror or e}")
    if not data.complete:
        _warn(f"{log} is truncated; plotted the {len(data.columns['t_s'])} ticks read")
    for p in paths:
        _say(str(p))


@app.command()
def export(
    log: Path = typer.Argument(..., help="An MCAP log"),
    format: str = typer.Option("csv", "--format", help="csv or parquet"),
    out: Path | None = typer.Option(None, "--out", help="Output file (default: beside the log)"),
) -> None:
    """Turn a log into a table (CSV or Parquet) for pandas."""
    from telelocomotion.logs.mcap import LogError
    from telelocomotion.logs.mcap import export as export_log

    try:
        if format not in ("csv", "parquet"):
            raise LogError(f"--format must be csv or parquet, got {format!r}")
        if format == "parquet":
            _require_extra("parquet")
        target = out or log.with_suffix(f".{format}")
        if not log.is_file():
            raise LogError(f"log not found: {log}")
        target.parent.mkdir(parents=True, exist_ok=True)  # as `run --out` does
        path = export_log(log, target, format)
    except LogError as e:
        _fail(str(e))
    except OSError as e:
        _fail(f"{e.filename or log}: {e.strerror or e}")
    _say(str(path))


@app.command()
def metrics(
    path: Path = typer.Argument(
        ..., help="A metrics.json written by `telelocomotion run`, or an MCAP log (serve's too)"
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the whole file as JSON"),
) -> None:
    """Show a metrics file: the results table against the paper (--json: the whole file).

    Given an MCAP log instead, compute its metrics (a serve log's with its summary and verdict)
    and print them as JSON."""
    if path.suffix == ".mcap":
        console.print_json(data=_log_metrics(path))
        return
    from telelocomotion.config import ConfigError
    from telelocomotion.experiments import read_metrics

    try:
        data = read_metrics(path)
    except ConfigError as e:
        _fail(str(e))
    if as_json:
        console.print_json(data=data)
        return
    items = list(data["experiments"].items())
    for name, m in items:
        cal = m.get("calibration") or {}
        human = f", human model {cal['mass_kg']:.2f} kg, {cal['com_height_m']:.3f} m" if (
            isinstance(cal.get("mass_kg"), int | float)
            and isinstance(cal.get("com_height_m"), int | float)
        ) else ""  # fmt: skip
        _say(f"{name}: pilot {m.get('pilot', '?')}, seed {m.get('seed', '?')}, "
             f"haptics {'on' if m.get('haptics', True) else 'off'}{human}")  # fmt: skip
    _comparison_table(items)
    if data["not_run"]:
        _say(f"not run: {', '.join(data['not_run'])}")
    if data["interrupted"]:
        _say("interrupted: true (the run was stopped by Ctrl-C)")


def _log_metrics(path: Path) -> dict:
    """The metrics of a log; for a serve log, with the run's summary and verdict."""
    from telelocomotion.analysis.metrics import compute_metrics
    from telelocomotion.experiments import METRIC_NAME
    from telelocomotion.logs.mcap import LogError, read_log
    from telelocomotion.runtime.servelog import is_serve_log, metadata_records, serve_view

    try:
        try:
            data = read_log(path)
        except LogError as e:
            raise LogError(f"{path} is not a metrics file, and not a readable log: {e}") from None
        meta, columns = data.metadata, data.columns
        experiment = meta.get("experiment")
        serve = is_serve_log(meta)
        if serve:
            columns, experiment = serve_view(columns, meta)
        if experiment is None:
            raise LogError(f"{path} has no experiment in its metadata")
        out = compute_metrics(columns, METRIC_NAME.get(experiment, experiment), meta=meta)
        if serve:
            summary = metadata_records(path).get("telelocomotion.serve", {}).get("summary")
            out["serve"] = {
                "start_utc": meta.get("start_utc"),
                "host": meta.get("host"),
                "config_sha256": meta.get("config_sha256"),
                "complete": data.complete,
                "summary": summary,
                "clean": summary.get("clean") if isinstance(summary, dict) else None,
            }
        return out
    except LogError as e:
        _fail(str(e))
    except (ValueError, KeyError, TypeError) as e:
        _fail(f"cannot compute the metrics of {path}: {e}")
    except OSError as e:
        _fail(f"{e.filename or path}: {e.strerror or e}")
    return {}


@app.command()
def serve(
    config: Path = typer.Option(..., "--config", help="Runtime TOML (see examples/serve.toml)"),
    duration: float | None = typer.Option(None, "--duration", help="Stop after S seconds"),
    no_status: bool = typer.Option(False, "--no-status", help="No live status line"),
    log: Path | None = typer.Option(None, "--log", help="MCAP log (overrides [log] path)"),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing log file"),
    view: bool = typer.Option(False, "--view", help="Watch it live in the browser"),
    view_port: int = typer.Option(8080, "--view-port", help="Port of the view on 127.0.0.1"),
) -> None:
    """Run the controller at 1 kHz against a real or emulated interface and robot over UDP."""
    from telelocomotion.runtime.serve import serve_main

    _check_duration(duration)
    raise typer.Exit(
        serve_main(
            config,
            duration,
            status=not no_status,
            log_path=log,
            overwrite=overwrite,
            view_port=view_port if view else None,
        )
    )


@app.command("view")
def view_log(
    log: Path = typer.Argument(..., help="An MCAP log of `telelocomotion run` or `serve`"),
    port: int = typer.Option(8080, "--port", help="Port on 127.0.0.1"),
) -> None:
    """Replay a log in 3D in the browser: pilot, robot, timeline and plots (Ctrl-C to quit)."""
    from telelocomotion.logs.mcap import LogError

    try:
        from telelocomotion.view.app import replay

        replay(log, port=port, ready=lambda url: console.print(f"view at [bold]{url}[/]"))
    except ImportError as e:
        _fail(str(e))
    except LogError as e:
        _fail(str(e))
    except ValueError as e:
        _fail(f"cannot show {log}: {e}")
    except OSError as e:
        _fail(f"cannot serve the view on port {port}: {e.strerror or e}")


@app.command()
def preflight(
    config: Path = typer.Option(..., "--config", help="Runtime TOML (see examples/serve.toml)"),
    wait: float = typer.Option(3.0, "--wait", help="Wait this long for each peer, s"),
    pacing: float = typer.Option(3.0, "--pacing", help="Pacing run per scheduling variant, s"),
    max_key_age: float = typer.Option(24.0, "--max-key-age", help="Keys older: NO-GO, h"),
) -> None:
    """Check keys, log, both links and this machine's pacing before a session: GO or NO-GO."""
    from telelocomotion.runtime.preflight import preflight_main

    raise typer.Exit(
        preflight_main(config, wait_s=wait, pacing_s=pacing, max_key_age_h=max_key_age)
    )


emulate_app = typer.Typer(
    help="Emulate the hardware behind the wire protocol, in wall-clock time.",
    rich_markup_mode=None,
)
app.add_typer(emulate_app, name="emulate")


@emulate_app.command("hmi")
def emulate_hmi(
    config: Path = typer.Option(..., "--config", help="Runtime TOML (see examples/serve.toml)"),
    duration: float | None = typer.Option(None, "--duration", help="Stop after S seconds"),
    script: str | None = typer.Option(
        None, "--script", help="step-in-place, walk, or an intent script (.toml/.csv)"
    ),
    seed: int | None = typer.Option(None, "--seed", help="Seed of the synthetic pilot"),
    pilot: str | None = typer.Option(None, "--pilot", help="synthetic or prescribed"),
    estop_at: float | None = typer.Option(None, "--estop-at", help="Send an e-stop at S s"),
    estop_clear_at: float | None = typer.Option(None, "--estop-clear-at", help="Clear it at S s"),
    record: Path | None = typer.Option(None, "--record", help="Save received frames (.npz)"),
    view: bool = typer.Option(False, "--view", help="Watch the pilot live in the browser"),
    view_port: int = typer.Option(8080, "--view-port", help="Port of the view on 127.0.0.1"),
) -> None:
    """The synthetic pilot behind the wire protocol, as if it were the interface hardware."""
    from telelocomotion.config import ConfigError
    from telelocomotion.runtime.emulators import emulate_hmi_main

    _check_duration(duration)
    intent = script
    try:
        if seed is not None:
            _check_seed(seed)
        if script is not None and script not in ("step-in-place", "walk"):
            intent = _load_script(Path(script))
    except ConfigError as e:
        _fail(str(e))
    raise typer.Exit(
        emulate_hmi_main(
            config,
            duration,
            intent,
            seed,
            pilot=pilot,
            estop_at_s=estop_at,
            estop_clear_at_s=estop_clear_at,
            record=record,
            view_port=view_port if view else None,
        )
    )


@emulate_app.command("robot")
def emulate_robot(
    config: Path = typer.Option(..., "--config", help="Runtime TOML (see examples/serve.toml)"),
    duration: float | None = typer.Option(None, "--duration", help="Stop after S seconds"),
    push: list[str] | None = typer.Option(None, "--push", help="START,DUR,FX,FY (repeatable)"),
    record: Path | None = typer.Option(None, "--record", help="Save the robot's states (.json)"),
    view: bool = typer.Option(False, "--view", help="Watch the robot live in the browser"),
    view_port: int = typer.Option(8080, "--view-port", help="Port of the view on 127.0.0.1"),
    robot: str = typer.Option(
        "lip", "--robot", help="lip (the reduced-order plant) or mujoco (the full body)"
    ),
) -> None:
    """The reduced-order (or full-body) robot behind the wire protocol, as if it were the robot."""
    from telelocomotion.robots.mujoco.config import ROBOTS
    from telelocomotion.runtime.emulators import emulate_robot_main

    _check_duration(duration)
    if robot not in ROBOTS:
        _fail(f"unknown robot {robot!r} (choose from {', '.join(ROBOTS)})")
    if robot == "mujoco":
        _require_extra("mujoco")
    raise typer.Exit(
        emulate_robot_main(
            config,
            duration,
            push=push or None,
            record=record,
            view_port=view_port if view else None,
            robot=robot,
        )
    )
