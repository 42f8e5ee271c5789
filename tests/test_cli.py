"""The command line: outputs, the log round trip, and every error path as a one-line error."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cli_checks import one_line_error
from telelocomotion.cli import app
from telelocomotion.logs.channels import NAMES
from telelocomotion.logs.mcap import McapSink, read_log
from telelocomotion.pilots.prescribed import PrescribedPilot
from telelocomotion.sim.runner import Simulation

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def walk_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("walk")
    res = invoke("run", "walk", "--pilot", "prescribed", "--out", out)
    assert res.exit_code == 0, res.output
    return out, res


def test_run_writes_metrics_and_a_log_the_official_reader_opens(walk_run):
    out, res = walk_run
    body = json.loads((out / "metrics.json").read_text())
    assert body["format"] == "telelocomotion-metrics/2" and body["interrupted"] is False
    metrics = body["experiments"]["walk"]
    for key in ("experiment", "seed", "duration_s", "fell", "robot_steps", "distance_m",
                "top_speed_mps", "rms_velocity_mps", "final_speed_mps", "hmi_force_peak_n",
                "dcm_sync_rmse", "step_time_error_mean_ms", "step_time_error_sd_ms",
                "versions", "parameters"):  # fmt: skip
        assert key in metrics, key
    assert metrics["experiment"] == "walk" and metrics["fell"] is False
    assert set(metrics["step_time_error_ms"]) == {"mean", "sd"}
    assert metrics["distance_m"] > 0.3 and metrics["final_speed_mps"] < 0.01
    assert "paper" in res.output  # the comparison table
    # The official mcap reader, with no project code: schema, JSON messages, metadata.
    from mcap.reader import make_reader

    with open(out / "walking.mcap", "rb") as f:
        reader = make_reader(f)
        ticks = [json.loads(m.data) for _, ch, m in reader.iter_messages()
                 if ch.topic == "/telelocomotion/tick"]  # fmt: skip
    assert len(ticks) == round(metrics["duration_s"] * 1000) + 1
    x = np.array([t["robot"]["com_x_m"] for t in ticks])
    assert x[-1] - x[0] == pytest.approx(metrics["distance_m"], abs=1e-9)


def test_export_csv_round_trips(walk_run, tmp_path):
    out, _ = walk_run
    res = invoke("export", out / "walking.mcap", "--format", "csv", "--out", tmp_path / "w.csv")
    assert res.exit_code == 0, res.output
    import pandas as pd

    df = pd.read_csv(tmp_path / "w.csv")
    log = read_log(out / "walking.mcap")
    assert list(df.columns) == list(NAMES)
    assert len(df) == len(log.columns["t_s"])
    for name in NAMES:  # every channel, every tick, to the bit (NaN where the log has NaN)
        np.testing.assert_array_equal(df[name].to_numpy(float), log.columns[name], err_msg=name)


def test_plot_redraws_from_the_log_alone(walk_run, tmp_path):
    out, _ = walk_run
    res = invoke("plot", out / "walking.mcap", "--out", tmp_path)
    assert res.exit_code == 0, res.output
    # The figure drawn from the log read back is the one the run drew from its own columns.
    assert (tmp_path / "walking.png").read_bytes() == (out / "walking.png").read_bytes()
    assert (tmp_path / "walking.pdf").read_bytes()[:5] == b"%PDF-"


def test_unknown_experiment(tmp_path):
    one_line_error(invoke("run", "jump", "--out", tmp_path), "unknown experiment", "jump")


def test_malformed_toml(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[controller\nkx_per_weight = ")
    one_line_error(invoke("run", "walk", "--config", cfg, "--out", tmp_path), "not valid TOML")


@pytest.mark.parametrize(
    "text,words",
    [
        ("[controller]\nkx = 3\n", ["unknown key controller.kx"]),
        ("[controller]\nkx_per_weight = -3\n", ["kx_per_weight"]),
        ("[controller]\nkx_per_weight = 'big'\n", ["controller.kx_per_weight", "number"]),
        ("[experiment]\nwalk_lean_m = 2.0\n", ["walk_lean_m"]),
        ("[experiment]\ndt_s = 0.1\n", ["dt_s"]),
        ("[rocket]\nthrust = 1\n", ["unknown key rocket"]),
        ("seed = 'x'\n", ["seed"]),
        ("[controller.gait]\ndown_height_m = 0.01\n", ["hysteresis"]),
        ("[controller]\nmax_step_m = 0.4\n", ["controller.max_step_m is the robot's", "[robot]"]),
        ("[controller.robot]\nmass_kg = 30.0\n", ["controller.robot is the robot's"]),
    ],
)
def test_bad_config_values_are_named(tmp_path, text, words):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    one_line_error(invoke("run", "walk", "--config", cfg, "--out", tmp_path / "o"), *words)


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    one_line_error(invoke("run", "walk", "--pilot", "prescribed", "--out", blocker / "sub"),
                    "not writable")  # fmt: skip


@pytest.mark.parametrize("command", ["plot", "export"])
def test_corrupt_or_truncated_logs(walk_run, tmp_path, command):
    out, _ = walk_run
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"\x00\x01 not an mcap file" * 100)
    one_line_error(invoke(command, garbage), "garbage.mcap")
    missing = tmp_path / "missing.mcap"
    one_line_error(invoke(command, missing))
    # A truncated log still gives what it holds (plot warns), never a traceback.
    data = (out / "walking.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    res = invoke(command, cut, "--out", tmp_path / ("cut.csv" if command == "export" else "f"))
    assert res.exit_code == 0 and "Traceback" not in res.output, res.output


def test_unknown_export_format(walk_run):
    out, _ = walk_run
    one_line_error(invoke("export", out / "walking.mcap", "--format", "xlsx"), "xlsx")


def test_a_bad_pilot_choice(tmp_path):
    one_line_error(invoke("run", "walk", "--pilot", "robot", "--out", tmp_path), "--pilot")
    one_line_error(invoke("run", "walk", "--pilot", tmp_path / "none.csv", "--out", tmp_path),
                    "not found")  # fmt: skip


def test_an_interrupted_run_leaves_a_readable_log(tmp_path):
    class Interrupting(PrescribedPilot):
        def advance(self, dt_s, haptic, disturbance_n=(0.0, 0.0)):
            if self.t > 2.5:
                raise KeyboardInterrupt
            return super().advance(dt_s, haptic, disturbance_n)

    path = tmp_path / "run.mcap"
    summary = Simulation(Interrupting(), sink=McapSink(path)).run(10.0)
    assert summary.interrupted
    log = read_log(path)
    assert log.complete and len(log.columns["t_s"]) == summary.ticks + 1
    assert log.metadata["pilot"]["kind"] == "prescribed"


def test_a_recorded_pilot_replays_from_the_log_or_its_csv(tmp_path):
    src = tmp_path / "src"
    assert invoke("run", "step-in-place", "--pilot", "prescribed", "--no-figures",
                  "--out", src).exit_code == 0  # fmt: skip
    original = json.loads((src / "metrics.json").read_text())["experiments"]["step-in-place"]
    log = src / "stepping_in_place.mcap"
    csv = tmp_path / "pilot.csv"
    assert invoke("export", log, "--out", csv).exit_code == 0
    for i, recording in enumerate((log, csv)):
        out = tmp_path / f"replay{i}"
        res = invoke("run", "step-in-place", "--pilot", recording, "--no-figures", "--out", out)
        assert res.exit_code == 0, res.output
        m = json.loads((out / "metrics.json").read_text())["experiments"]["step-in-place"]
        # The same measurements drive the same controller: the same steps, the same robot.
        assert m["robot_steps"] == original["robot_steps"] >= 19
        assert m["distance_m"] == pytest.approx(original["distance_m"], abs=1e-6)
        pilot = m["parameters"]["pilot"]
        assert pilot["kind"] == "replay" and pilot["reacts_to_haptics"] is False


def test_study_table_counts_every_run_that_ended_fallen(tmp_path, monkeypatch):
    """The table's first row is every run that ended fallen, whoever fell first: a robot that
    falls after its pilot walked off the plates (device hold) still ended fallen. Before
    round nine the table showed only the falls blamed on the robot ("0/20" with 3 fallen)."""
    import telelocomotion.experiments as ex
    from telelocomotion.experiments.study import fall_outcome

    runs = {  # seed: metrics (only the keys the outcome reads, and no metric values)
        0: {"fell": False, "pilot_fell": False},
        1: {"fell": True, "pilot_fell": False, "fall_time_s": 6.0, "device_first_hold_s": 5.5},
        2: {"fell": True, "pilot_fell": False, "fall_time_s": 4.0},
        3: {"fell": True, "pilot_fell": True, "fall_time_s": 7.0, "pilot_fall_time_s": 6.9},
    }
    outcomes = [fall_outcome(runs[k]) for k in sorted(runs)]
    assert outcomes == ["none", "pilot-left", "robot", "pilot"]

    def fake_study(name, seeds, out_dir, **kw):
        return {
            "experiment": name, "seeds": list(runs), "interrupted": False, "falls": 3,
            "fall_seeds": [1, 2, 3], "robot_falls": 1, "pilot_falls": 1, "pilot_left": 1,
            "robot_fall_seeds": [2], "pilot_fall_seeds": [3], "pilot_left_seeds": [1],
            "metrics": {},
        }  # fmt: skip

    monkeypatch.setattr(ex, "run_study", fake_study)
    res = invoke("study", "walk", "--seeds", "4", "--out", str(tmp_path / "s"))
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    row = next(x for x in lines if "runs ended" in x)
    assert "3/4" in row and "seeds 1, 2, 3" in row
    assert "1/4" in next(x for x in lines if "robot fell first" in x)
    assert "seeds 1" in next(x for x in lines if "pilot left" in x)
