"""benchmarks/experiment: --quick end to end (data, variants, evaluation, report) and its claim intervals."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_quick_experiment_writes_the_report(tmp_path):
    out = tmp_path / "report"
    subprocess.run([sys.executable, "-m", "benchmarks.experiment", "--quick", "--work", str(tmp_path / "work"),
                    "--out", str(out), "--threads", "1", "--verify", "mesh_depth"],
                   check=True, cwd=REPO)
    text = (out / "results.md").read_text()
    for heading in ("paper Table 1", "paper Table 2", "Oracle-state", "Model-free baselines", "## Commands",
                    "## Moving-object pixels on 1 more held-out episodes", "a method change, not in the paper",
                    "## What the moving-object metric rewards", "Claims on the 1 more episodes:"):
        assert heading in text
    for label in ("state (AdaLN)", "mesh, raw actions", "train logged / test nominal", "composite (raw clips)",
                  "(default model), 30 steps", "moving-object pixels x100 in the loss", "--moving-weight 100 ",
                  "(default model), 30 steps, 1-step sampling |", "| static blurred 0.5 px |", "--steps 1 ",
                  "--logit-mean 8 --logit-std 0 -o", "trained at noise level 1 only, 1-step sampling |"):
        assert label in text
    assert "h2r prepare" in text and "--signal logged" in text and "Machine:" in text
    assert text.count("| *control: static blurred 1 px* |") == 6  # the model-free controls under every table
    assert f"with mujoco {metadata.version('mujoco')}, " in text  # which simulator made the episodes
    strips = sorted(p.name for p in (out / "results").glob("strip_*.png"))
    assert len(strips) == 11
    data = json.loads((out / "results" / "experiment.json").read_text())
    runs = set(data["train_s"])
    assert len(runs) == 8  # logged mesh_depth trained once, tested on logged and nominal clips
    psnr = data["results"]["default"]["0"]["methods"]["model"]["mean"]["psnr"]
    assert 0 < psnr < 100
    assert sorted(data["test_results"]) == ["default", "default_mean", "mesh_depth", "mesh_depth_moving",
                                            "mesh_depth_moving_mean", "regression"]  # the extra held-out episodes
    assert data["test_results"]["default_mean"]["0"]["steps"] == 1 and data["results"]["default"]["0"]["steps"] is None
    extra = data["test_results"]["default"]["0"]
    assert extra["data"].endswith("test_clips_nominal") and extra["clips"] > 0
    blur = data["controls"]["test_"]["methods"]["static blurred 1 px"]["clips"]
    assert set(blur) == set(extra["methods"]["static"]["clips"])  # the controls score the same clips
    assert "--heldout 1 --static first_frame\n" in text and "--seed 2 " in text
    assert data["reproduced"]["nominal_mesh_depth_s0"]["identical"]  # retrained from scratch, same weights
    assert "## Reproducibility" in text and "`nominal_mesh_depth_s0`: weights bit-identical" in text

    controls = sorted((tmp_path / "work" / "controls").iterdir())
    assert [p.name for p in controls] == ["blur_0.5_1_2_9f.json", "test_blur_0.5_1_2_9f.json"]
    stamps = [p.stat().st_mtime_ns for p in controls]
    again = subprocess.run([sys.executable, "-m", "benchmarks.experiment", "--quick", "--work", str(tmp_path / "work"), "--out", str(tmp_path / "again"), "--report-only", "--threads", "1"],
                           check=True, cwd=REPO, capture_output=True, text=True)
    assert "not run" not in again.stdout  # everything was done: the report is rebuilt from the runs
    assert [p.stat().st_mtime_ns for p in controls] == stamps  # the controls are read back, not recomputed
    assert (tmp_path / "again" / "results.md").read_text().split("Machine:")[1].split("\n", 1)[1] == \
        text.split("Machine:")[1].split("\n", 1)[1]

    design, report, run_module, ship = (_experiment(name) for name in ("design", "report", "run", "ship"))
    run = {key: {v: {int(k): r for k, r in seeds.items()} for v, seeds in data[key].items()}
           for key in ("results", "test_results")} | {"train_s": data["train_s"]}
    runner = run_module.Runner(None)
    runner.commands = text.split("```\n")[1].split("\n```")[0].splitlines()
    card_dir = ship.ship_default(tmp_path / "work", run, 0, runner, design.QUICK, tmp_path / "default")
    assert sorted(p.name for p in card_dir.iterdir()) == ["MODEL_CARD.md", "config.json", "model.safetensors"]
    card = (card_dir / "MODEL_CARD.md").read_text()
    assert "mesh_depth" in card and f"{psnr:.2f}" in card and "h2r simdata" in card and "--signal nominal" in card
    assert "--steps 30 " in card and "runs/nominal_mesh_depth_s0_30steps" in card
    assert "On 1 more held-out episodes" in card
    assert "episodes of `panda_inspire` (`h2r simdata`, seed 1) of 20 frames at 32x48" in card  # read from the run
    assert "command for 30 steps, where the other variants train 10" in card

    skipping = dataclasses.replace(design.QUICK, skipped=("regression",))  # a scale that does not run it
    unrun = {key: run[key] | {"regression": {}} for key in ("results", "test_results")}
    text_skip = report.report(run | unrun | {k: data[k] for k in ("controls", "reproduced", "data_provenance")},
                              [0], skipping, runner, tmp_path / "skip", 0.0).split("## Commands")[0]
    assert "Not run at this scale: `regression`" in text_skip and "not run yet" not in text_skip
    assert "A regression model" not in text_skip and "the regression model beats" not in text_skip

    subprocess.run([sys.executable, str(REPO / "benchmarks" / "rerun_check.py"), "--work", str(tmp_path / "work"),
                    "--committed", str(out / "results" / "experiment.json"), "-o", str(tmp_path / "rerun.json")],
                   check=True, cwd=REPO, capture_output=True)
    rerun = json.loads((tmp_path / "rerun.json").read_text())  # the same evaluations: the same numbers
    assert len(rerun["means"]) == 3 * (len(data["results"]) + len(data["test_results"]))
    assert all(row["then"] == row["now"] for row in rerun["means"])
    psnr_claims = [row for row in rerun["claims"] if row["metric"] == "psnr"]  # (no quick clip has motion)
    assert len(psnr_claims) >= 4 and all(row["then"] == row["now"] for row in psnr_claims)
    assert rerun["rerun_data_provenance"][""]["packages"]["mujoco"] == metadata.version("mujoco")


def test_claim_intervals_resample_whole_episodes():
    """Clips of one episode move together: the episode interval spans the two episodes' means, the clip one not."""
    statistics = _experiment("statistics")
    assert statistics.episode_of("episode_000036_moving_00034") == "episode_000036"
    a = {f"episode_00000{e}_{cam}_{start:05d}": {"psnr": 1.0 if e == 0 else -1.0}
         for e in (0, 1) for cam in ("fixed", "moving") for start in range(0, 85, 17)}
    b = {name: {"psnr": 0.0} for name in a}
    d = statistics.paired_difference(a, b, "psnr")
    assert d["mean"] == 0.0 and d["clips"] == 20 and d["episodes"] == 2
    assert d["episodes_ci"] == (-1.0, 1.0)
    assert -0.6 < d["clips_ci"][0] < -0.2 and 0.2 < d["clips_ci"][1] < 0.6


def _experiment(name: str):
    """Module ``name`` of the benchmarks/experiment package, imported as ``experiment.<name>`` (as rerun_check
    imports it)."""
    import importlib.util

    if "experiment" not in sys.modules:
        spec = importlib.util.spec_from_file_location("experiment", REPO / "benchmarks" / "experiment" / "__init__.py")
        package = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = package  # its modules import each other relative to it
        spec.loader.exec_module(package)
    return importlib.import_module(f"experiment.{name}")
