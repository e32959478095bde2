"""``h2r train``: a bad training option is one line on stderr, exit 2, and no checkpoint."""

from __future__ import annotations

import pytest
from synthetic import write_clips

from h2r.cli import main


@pytest.mark.parametrize("option, value, message", [("--moving-weight", "0", "moving_weight must be > 0"),
                                                    ("--logit-std", "-1", "logit_std must be >= 0")])
def test_a_bad_option_is_one_line_and_exit_2(tmp_path, capsys, option, value, message):
    write_clips(tmp_path / "clips", 4, 16, 24, rows=[4], speeds=[2.0])
    assert main(["train", "--data", str(tmp_path / "clips"), option, value, "-o", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err
    assert not (tmp_path / "run" / "checkpoint").exists()
