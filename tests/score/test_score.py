"""``h2r score``: the scores, their aggregate, the frame strip, and the inputs it refuses before any work."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from conftest import FRAMES, H, W, simulated_clip

from h2r.cli import main
from h2r.formats.hand_clip import save_hand_clip
from h2r.formats.scene_truth import save_simulated_clip
from h2r.pipeline import ConvertConfig, retarget_stage
from h2r.score import BLUR_PX, ScoreConfig, best_blur, bootstrap_ci, check_inputs, object_pixels, score, video_scores
from h2r.sim.ground_truth import render_ground_truth
from h2r.stages.conditions import render_stage

METHODS = ("static", "composite", "blur", "overlay")


@pytest.fixture(scope="module")
def scored(clip_dir):
    """Both clips scored without a model (clip 0: an object is lifted; clip 1: nothing moves)."""
    return score(check_inputs([clip_dir], ScoreConfig()), ScoreConfig())


def test_static_scores_lower_object_psnr_where_objects_move_than_where_none_do(scored, clip_dir):
    """Where nothing moves the object metric is undefined (null); the same PSNR over every object of that clip
    shows what the static frame scores on objects that stay put: near the cap."""
    moving, still = scored[0]["clips"]
    assert moving["moved_objects"] == ["object0"] and still["moved_objects"] == []
    assert still["methods"]["static"]["object_psnr"] is None
    clip, truth = simulated_clip(4, moving=False)
    trajectory, _ = retarget_stage(clip, ConvertConfig())
    bundle = render_stage(trajectory, clip)
    gt = render_ground_truth(clip, truth, trajectory)
    still_objects = video_scores(bundle.static_rgb, gt, object_pixels(gt, np.ones(len(truth.object_names), bool)))
    assert still_objects["object_psnr"] > 40.0
    assert moving["methods"]["static"]["object_psnr"] < still_objects["object_psnr"] - 10.0


def test_overlay_beats_static_on_object_pixels_of_a_lift(scored):
    lift = scored[0]["clips"][0]
    assert lift["task"] == "grasp_lift"
    assert lift["methods"]["overlay"]["object_psnr"] > lift["methods"]["static"]["object_psnr"] + 3.0


def test_summary_means_intervals_and_chosen_blur(scored):
    results, strip = scored
    clips = results["clips"]
    for method in METHODS:
        row = results["summary"][method]
        assert row["clips"] == 2
        for metric in ("psnr", "ssim", "robot_psnr"):
            values = [c["blur"][f"{results['blur_px']:g}"] if method == "blur" else c["methods"][method]
                      for c in clips]
            assert row[metric]["mean"] == pytest.approx(np.mean([v[metric] for v in values]))
            lo, hi = row[metric]["ci95"]
            assert lo <= row[metric]["mean"] <= hi
        assert row["object_psnr"]["clips"] == 1
    assert results["blur_chosen_by"] == "object_psnr"
    best = max(BLUR_PX, key=lambda s: clips[0]["blur"][f"{s:g}"]["object_psnr"])
    assert results["blur_px"] == best
    assert results["differences"] == {}  # no model
    assert results["grasp_replay"]["clips"] == 1 and results["grasp_replay"]["clips_without_moved_objects"] == 1
    assert strip.shape == (6 * H, 5 * W, 3)  # human input, ground truth, static, composite, blur, overlay
    assert results["strip"]["clip"] == clips[0]["clip"]


def test_bootstrap_interval_and_blur_choice():
    assert bootstrap_ci(np.full(5, 3.0)) == (3.0, 3.0)
    lo, hi = bootstrap_ci(np.arange(100.0))
    assert 40 < lo < 49.5 < hi < 59
    records = [{"blur": {f"{s:g}": {"object_psnr": -abs(s - 2.0), "psnr": 0.0} for s in BLUR_PX}}]
    assert best_blur(records) == ("2", "object_psnr")


def test_cli_writes_results_and_strip(clip_dir, tmp_path, capsys):
    out, strip = tmp_path / "results.json", tmp_path / "strip.png"
    assert main(["score", str(clip_dir), "--robot", "panda_inspire", "-o", str(out), "--strip", str(strip),
                 "--limit", "1"]) == 0
    results = json.loads(out.read_text())
    assert len(results["clips"]) == 1 and results["robot"] == "panda_inspire"
    assert set(results["summary"]) == {"model", "static", "composite", "blur", "overlay"}  # the shipped model
    assert {"success_rate", "clips", "object_final_err_m"} <= set(results["grasp_replay"])
    assert "model - static: object_psnr" in results["differences"]
    assert results["provenance"]["code"].startswith("h2r")
    assert cv2.imread(str(strip)).shape == (7 * H, 5 * W, 3)
    assert "scored 1 clips" in capsys.readouterr().out


def _refused(tmp_path, capsys, args):
    out = tmp_path / "results.json"
    assert main(["score", *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "error" in err
    assert not out.exists() and not list(tmp_path.glob(".results*"))
    return err


def test_refuses_a_plain_hand_clip(tmp_path, capsys):
    clip, _ = simulated_clip(3, moving=True)
    (tmp_path / "plain").mkdir()
    save_hand_clip(tmp_path / "plain" / "clip.npz", clip)
    assert "not a simulated human clip" in _refused(tmp_path, capsys, [str(tmp_path / "plain")])


def test_refuses_an_empty_folder(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert "no .npz clips" in _refused(tmp_path, capsys, [str(tmp_path / "empty")])


def test_refuses_clips_of_different_sizes(tmp_path, capsys, clip_dir):
    (tmp_path / "mixed").mkdir()
    save_simulated_clip(tmp_path / "mixed" / "a.npz", *simulated_clip(3, moving=True))
    save_simulated_clip(tmp_path / "mixed" / "b.npz", *simulated_clip(3, moving=True, size=(40, 64)))
    assert "different image sizes" in _refused(tmp_path, capsys, [str(tmp_path / "mixed")])


def test_refuses_an_unknown_robot(tmp_path, capsys, clip_dir):
    assert "unknown robot" in _refused(tmp_path, capsys, [str(clip_dir), "--robot", "no_such_robot"])


@pytest.mark.slow
def test_on_humansim_clips_overlay_beats_static_on_lifts_and_reaches_have_no_object_score(tmp_path):
    humansim = pytest.importorskip("h2r.sim.humansim")
    from h2r.formats.scene_truth import save_simulated_clip as save
    from h2r.score import score_clip

    cfg, found = humansim.HumanSimConfig(height=H, width=W, n_frames=2 * FRAMES), {"grasp_lift": [], "reach": []}
    for index in range(16):
        clip, truth = humansim.simulate_clip(11, index, cfg)
        if truth.task in found and len(found[truth.task]) < 2:
            save(tmp_path / f"clip_{index:05d}.npz", clip, truth)
            found[truth.task].append(tmp_path / f"clip_{index:05d}.npz")
    assert len(found["grasp_lift"]) == 2 and found["reach"]
    lifts = [score_clip(p, ScoreConfig()).record["methods"] for p in found["grasp_lift"]]
    overlay, static = (np.mean([m[k]["object_psnr"] for m in lifts]) for k in ("overlay", "static"))
    assert overlay > static
    reach = score_clip(found["reach"][0], ScoreConfig()).record
    assert reach["moved_objects"] == [] and np.isnan(reach["methods"]["static"]["object_psnr"])
