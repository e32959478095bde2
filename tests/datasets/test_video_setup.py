"""Where h2r finds MediaPipe Hands for videos: ``$H2R_MEDIAPIPE_PYTHON`` first, else ``./bootstrap.sh video``'s
``.venv-mediapipe``; a one-line error naming ``./bootstrap.sh video`` when neither is there."""

from __future__ import annotations

import pytest

from h2r.datasets import mediapipe_hands
from h2r.datasets.mediapipe_hands import PYTHON_ENV, MediaPipeDetector
from h2r.errors import H2RError


@pytest.fixture
def bootstrap_python(tmp_path, monkeypatch):
    python = tmp_path / ".venv-mediapipe" / "bin" / "python"
    monkeypatch.setattr(mediapipe_hands, "DEFAULT_PYTHON", python)
    return python


def test_the_bootstrap_environment_is_found_without_the_variable(bootstrap_python, monkeypatch):
    bootstrap_python.parent.mkdir(parents=True)
    bootstrap_python.write_text("")
    monkeypatch.delenv(PYTHON_ENV, raising=False)
    assert MediaPipeDetector.from_env().python == str(bootstrap_python)


def test_the_variable_wins_over_the_bootstrap_environment(bootstrap_python, tmp_path, monkeypatch):
    bootstrap_python.parent.mkdir(parents=True)
    bootstrap_python.write_text("")
    other = tmp_path / "other-python"
    other.write_text("")
    monkeypatch.setenv(PYTHON_ENV, str(other))
    assert MediaPipeDetector.from_env().python == str(other)


def test_without_either_the_error_names_the_bootstrap_step(bootstrap_python, monkeypatch):
    monkeypatch.delenv(PYTHON_ENV, raising=False)
    with pytest.raises(H2RError, match=r"run \./bootstrap\.sh video .*mediapipe==0\.10\.21") as error:
        MediaPipeDetector.from_env()
    assert "\n" not in str(error.value)


def test_the_bootstrap_location_is_the_repository_root():
    root = mediapipe_hands.DEFAULT_PYTHON.parents[2]
    assert (root / "bootstrap.sh").is_file() and ".venv-mediapipe/" in (root / ".gitignore").read_text().split()
