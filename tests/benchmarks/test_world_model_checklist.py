"""benchmarks/world_model_checklist: #21's margins read from eval and score results, and when each holds."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def checklist(monkeypatch):
    monkeypatch.syspath_prepend(str(REPO / "benchmarks"))  # it imports benchmarks/experiment as `experiment`
    spec = importlib.util.spec_from_file_location("world_model_checklist", REPO / "benchmarks" / "world_model_checklist.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _evaluation(model_moving: dict[str, float]) -> dict:
    """An `h2r eval` result: two episodes of two clips; static 10 dB, composite 11, blurs 12 and 11.5."""
    baselines = {"static": 10.0, "composite": 11.0, "static blurred 1 px": 12.0, "static blurred 2 px": 11.5}
    clips = list(model_moving)
    methods = {name: {"mean": {"psnr_moving": value}, "clips": {c: {"psnr_moving": value, "psnr": 20.0} for c in clips}}
               for name, value in baselines.items()}
    methods["model"] = {"mean": {}, "clips": {c: {"psnr_moving": v, "psnr": 20.0} for c, v in model_moving.items()}}
    return {"methods": methods}


def test_a_margin_holds_only_above_its_target_with_its_episode_interval_clear_of_zero(checklist):
    steady = {f"episode_00000{e}_fixed_{s:05d}": 13.5 for e in (0, 1) for s in (0, 17)}
    rows = {r["criterion"]: r for r in checklist.eval_rows(_evaluation(steady), "robot", ("static", "blur"), 1.0)}
    assert rows["robot: moving-object PSNR - static blurred 1 px"]["mean"] == pytest.approx(1.5)  # the best blur
    assert rows["robot: moving-object PSNR - static blurred 1 px"]["holds"]
    assert rows["robot: moving-object PSNR - static"]["holds"]
    # one episode far above, one below: the same mean margin, an interval across zero
    split = {name: (19.0 if name.startswith("episode_000000") else 8.0) for name in steady}
    rows = {r["criterion"]: r for r in checklist.eval_rows(_evaluation(split), "robot", ("blur",), 1.0)}
    row = rows["robot: moving-object PSNR - static blurred 1 px"]
    assert row["mean"] == pytest.approx(1.5) and row["ci95"][0] < 0 and not row["holds"]


def test_human_rows_read_the_score_differences_and_the_robot_may_be_a_decibel_below(checklist):
    def entry(mean, low):
        return {"mean": mean, "ci95": [low, mean + 1], "clips": 40}
    differences = {f"model - {b}: {m}": entry(1.2, 0.1) for b in ("static", "composite", "blur", "overlay")
                   for m in ("psnr", "object_psnr", "robot_psnr")}
    differences["model - blur: object_psnr"] = entry(1.2, -0.1)  # interval not clear of zero
    differences["model - composite: robot_psnr"] = entry(-0.9, -1.5)  # within the decibel allowed
    rows = {r["criterion"]: r for r in checklist.human_rows({"differences": differences}, "h")}
    assert rows["h: object PSNR - static"]["holds"] and not rows["h: object PSNR - blur"]["holds"]
    assert rows["h: robot PSNR - composite"]["holds"] and rows["h: PSNR - composite"]["holds"]
    assert math.isinf(rows["h: object PSNR - overlay (reported, no target)"]["target"])


def test_few_steps_may_be_at_most_the_tolerance_below_many_steps(checklist):
    def score(values, steps):
        return {"steps": steps, "clips": [{"clip": f"c{i}", "methods": {"model": {"object_psnr": v}}}
                                          for i, v in enumerate(values)]}
    many = score([15.0, 16.0, None], 50)
    assert checklist.fewstep_row(score([14.8, 15.8, 9.0], None), many)["holds"]  # -0.2 dB, the third clip has none
    row = checklist.fewstep_row(score([14.5, 15.5, 9.0], None), many)
    assert row["mean"] == pytest.approx(-0.5) and row["n"] == 2 and not row["holds"]
