"""The error boundary of every verb: OS errors, damaged files, bugs and argument errors, each in few lines."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from h2r.cli import main

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "hand_clip.npz"


def _run(capsys, argv: list[str]) -> tuple[int, list[str]]:
    code = main(argv)
    return code, capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize("error, words", [
    (PermissionError(errno.EACCES, "Permission denied", "OUT/c.npz"), "OUT/c.npz: permission denied; check its"),
    (IsADirectoryError(errno.EISDIR, "Is a directory", "OUT/c.npz"), "OUT/c.npz: is a directory; it is a folder"),
    (OSError(errno.ENOSPC, "No space left on device", "OUT/c.npz"), "no space left on device; the disk is full"),
])
def test_an_os_error_on_an_output_is_one_line_naming_the_file(error, words, capsys, monkeypatch, tmp_path):
    import h2r.formats.hand_clip as hand_clip

    def fail(path, clip):
        raise error

    monkeypatch.setattr(hand_clip, "save_hand_clip", fail)
    code, err = _run(capsys, ["hands", str(EXAMPLE), "-o", str(tmp_path / "c.npz")])
    assert code == 2 and len(err) == 1 and words in err[0], err


def test_an_unwritable_output_folder_is_refused_before_any_work(capsys, monkeypatch, tmp_path):
    import h2r.stages.retargeting as retargeting

    monkeypatch.setattr(os, "access", lambda path, mode: False)  # as for a read-only folder (tests run as root)
    monkeypatch.setattr(retargeting, "retarget_clip", lambda *a, **k: pytest.fail("retargeted before the check"))
    code, err = _run(capsys, ["retarget", str(EXAMPLE), "-o", str(tmp_path / "sub" / "t.npz")])
    assert code == 2 and err == [f"h2r retarget: error: {tmp_path / 'sub' / 't.npz'}: cannot be written, folder "
                                 f"{tmp_path} is not writable; check its permissions or choose another output"]


def test_an_output_below_a_file_is_refused_before_any_work(capsys, monkeypatch, tmp_path):
    import h2r.stages.retargeting as retargeting

    (tmp_path / "file").write_text("")
    monkeypatch.setattr(retargeting, "retarget_clip", lambda *a, **k: pytest.fail("retargeted before the check"))
    code, err = _run(capsys, ["retarget", str(EXAMPLE), "-o", str(tmp_path / "file" / "t.npz")])
    assert code == 2 and len(err) == 1 and "is a file, not a folder" in err[0]


def test_a_bug_is_one_line_exit_1_and_verbose_shows_the_traceback(capsys, monkeypatch, tmp_path):
    import h2r.formats.hand_clip as hand_clip

    def bug(path, clip):
        raise RuntimeError("something the code did not expect\nsecond line")

    monkeypatch.setattr(hand_clip, "save_hand_clip", bug)
    code, err = _run(capsys, ["hands", str(EXAMPLE), "-o", str(tmp_path / "c.npz")])
    assert code == 1 and len(err) == 1 and "internal error: RuntimeError: something the code" in err[0]
    with pytest.raises(RuntimeError):
        main(["-v", "hands", str(EXAMPLE), "-o", str(tmp_path / "c.npz")])


def test_argument_errors_are_two_lines(capsys):
    code, err = _run(capsys, ["render", "T", "--clip", "C", "-o", "S", "--size", "0x0"])
    assert code == 2 and err == ["h2r render: error: argument --size: size must be HxW with positive integers, "
                                 "e.g. 64x112 (got '0x0')", "h2r render: see `h2r render --help` for the usage"]
    assert main(["--version"]) == 0
