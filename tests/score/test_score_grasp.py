"""``h2r score`` retargets as ``h2r convert`` does: the grasp terms on a simulated clip's objects with ``--grasp``
passed through, and the results say which."""

from __future__ import annotations

import json

import pytest

from h2r.cli import main
from h2r.formats.scene_truth import load_scene_truth
from h2r.stages.retargeting import GRASP_OFF


def _score(clip_dir, out, *flags):
    assert main(["score", str(clip_dir), "--limit", "1", "-o", str(out), *flags]) == 0
    return json.loads(out.read_text())


@pytest.mark.slow
def test_score_records_whether_the_grasp_terms_were_used(clip_dir, tmp_path, capsys):
    objects = len(load_scene_truth(clip_dir / "clip_00000.npz").object_names)
    on = _score(clip_dir, tmp_path / "on.json", "--grasp")
    assert "grasp terms on 1 of 1 clips" in capsys.readouterr().out
    off = _score(clip_dir, tmp_path / "off.json")
    assert on["grasp"] is True and off["grasp"] is False
    assert on["clips"][0]["retarget"]["grasp"] == f"on: {objects} objects of the clip's scene"
    assert off["clips"][0]["retarget"]["grasp"] == GRASP_OFF
    assert on["grasp_replay"]["grasp_terms_on_clips"] == 1 and off["grasp_replay"]["grasp_terms_on_clips"] == 0
