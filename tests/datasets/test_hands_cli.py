"""``h2r hands``: summary, conversion to a hand clip, and one-line errors with exit code 2."""

from __future__ import annotations

import json

import numpy as np
from test_dexycb import _write_sequence as write_dexycb

from h2r.cli import main
from h2r.formats.hand_clip import load_hand_clip


def test_converts_a_dexycb_folder_to_a_hand_clip(tmp_path, capsys):
    camera = write_dexycb(tmp_path / "dexycb")
    assert main(["hands", str(camera), "-o", str(tmp_path / "clip.npz"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["format"] == "dexycb" and summary["frames"] == 3 and summary["visible_frames"] == 2
    assert summary["streams"] == ["rgb", "depth", "hand_mask"]
    clip = load_hand_clip(tmp_path / "clip.npz")
    assert clip.side == "left" and np.isfinite(clip.keypoints[0]).all()


def test_unknown_input_exits_2_with_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["hands", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("h2r hands: error: ") and err.count("\n") == 1 and "DexYCB" in err
