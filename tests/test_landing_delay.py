"""``BalanceParams.predict_landing_delay`` (issue 9, round nine): the lateral capture placement
aimed at the frontal DCM predicted for when the robot reports its touch-down, with the delay
measured on the robot (``ControllerState.landing_delay_s``)."""

from __future__ import annotations

import pytest

from telelocomotion.control.controller import (
    BalanceParams,
    ControllerParams,
    TelelocomotionController,
)
from telelocomotion.experiments import PilotChoice
from telelocomotion.ports import Support


def _landings(monkeypatch) -> list[tuple[float, float]]:
    """Record, at every touch-down the robot reports, the measured landing delay (s) and how
    far the frontal DCM lies inside the foot that landed, toward the stance foot (m)."""
    out: list[tuple[float, float]] = []
    step = TelelocomotionController.step

    def recording(self, m, r):
        before = self.state.robot_support
        res = step(self, m, r)
        if before is not Support.DOUBLE and self.state.robot_support is Support.DOUBLE:
            landed, stance = (r.right, r.left) if before is Support.LEFT else (r.left, r.right)
            side = 1.0 if landed.y_m > stance.y_m else -1.0
            xi_y = r.com_y_m + r.com_vy_mps / self._wr
            out.append((self.state.landing_delay_s, side * (landed.y_m - xi_y)))
        return res

    monkeypatch.setattr(TelelocomotionController, "step", recording)
    return out


def test_on_the_lip_plant_the_delay_is_zero_and_the_option_changes_nothing(
    monkeypatch, tmp_path
):
    """The LIP plant applies a command over the following tick, and the controller dates a
    support change to the report before the one that shows it (``_observe_support``): every
    commanded touch-down is dated at its command, so the measured delay is exactly 0 and the
    option is a no-op there. The controller measures the delay with the option off too."""
    from telelocomotion.experiments.run import run_experiment

    landings = _landings(monkeypatch)
    off = run_experiment("walk", tmp_path / "off", seed=0, figures=False).metrics
    monkeypatch.undo()
    assert len(landings) >= 20 and all(d == 0.0 for d, _ in landings)
    cfg = {"controller": {"balance": {"predict_landing_delay": True}}}
    on = run_experiment("walk", tmp_path / "on", seed=0, config=cfg, figures=False).metrics
    for key in ("distance_m", "robot_steps", "dcm_sync_rmse", "hmi_force_peak_n"):
        assert on[key] == off[key]


def test_off_for_the_lip_on_for_the_full_body_and_refused_by_the_batch_engine():
    pytest.importorskip("mujoco")
    from telelocomotion.engines.batch.state import controller_params
    from telelocomotion.experiments.run import validate_config

    _, lip, _ = validate_config("walk", {}, "lip")
    _, body, _ = validate_config("walk", {}, "mujoco")
    assert not lip.balance.predict_landing_delay and body.balance.predict_landing_delay
    with pytest.raises(ValueError, match="predict_landing_delay"):
        controller_params(ControllerParams(balance=BalanceParams(predict_landing_delay=True)))


def test_a_sampled_pilot_walk_lands_every_foot_outside_the_dcm_only_with_the_delay(
    monkeypatch, tmp_path
):
    """Sampled pilot 2 walking the full body: the foot takes 20 to 60 ms to come down after
    its touch-down command. Without the delay in the prediction one landing leaves the frontal
    DCM 3.4 cm outside the foot that landed, and the robot falls; with it (the shipped
    setting) every landing has the DCM at least 2 cm inside that foot, and the robot stands."""
    pytest.importorskip("mujoco")
    from telelocomotion.experiments.run import run_experiment

    def walk(predict: bool):
        landings = _landings(monkeypatch)
        cfg = {"controller": {"balance": {"predict_landing_delay": predict}}}
        m = run_experiment(
            "walk", tmp_path / str(predict), seed=2, config=cfg, figures=False, robot="mujoco",
            pilot=PilotChoice.parse("sampled"),
        ).metrics  # fmt: skip
        monkeypatch.undo()
        return m, landings

    off, landed_off = walk(False)
    on, landed_on = walk(True)
    assert off["fell"] and min(inside for _, inside in landed_off) < 0.0
    assert not on["fell"] and len(landed_on) >= 20
    assert min(inside for _, inside in landed_on) > 0.02
    delays = [d for d, _ in landed_on]
    assert min(delays) > 0.01 and max(delays) < 0.1  # the foot's way down, not one tick
