"""Loading rules: diffusers is asked for safetensors only; the HO-3D unpickler rebuilds nothing but arrays."""

from __future__ import annotations

import pickle
import types
from pathlib import Path

import numpy as np
import pytest

from worldmodel.config import WanModelConfig
from worldmodel.wan import BASE_IN_CHANNELS, _load_base


def test_wan_weights_load_only_as_safetensors(tmp_path):
    calls = []

    def loader(name: str):
        def from_pretrained(root, **kwargs):
            calls.append((name, kwargs))
            return types.SimpleNamespace(config=types.SimpleNamespace(in_channels=BASE_IN_CHANNELS))
        return types.SimpleNamespace(from_pretrained=from_pretrained)

    for sub in ("transformer", "vae"):
        (tmp_path / sub).mkdir()
    fake = types.SimpleNamespace(WanTransformer3DModel=loader("transformer"), AutoencoderKLWan=loader("vae"))
    _load_base(fake, WanModelConfig(weights=str(tmp_path)))
    assert [name for name, _ in calls] == ["transformer", "vae"]
    assert all(kw["use_safetensors"] is True and kw["local_files_only"] is True for _, kw in calls)


class _Evil:
    def __reduce__(self):
        return (Path.touch, (Path("/nonexistent-dir/h2r-pwned"),))


def test_ho3d_meta_unpickler_refuses_anything_but_arrays(tmp_path):
    from h2r.datasets.ho3d import read_meta
    from h2r.errors import H2RError

    good = tmp_path / "good.pkl"
    good.write_bytes(pickle.dumps({"handJoints3D": np.zeros((21, 3)), "camMat": np.eye(3)}, protocol=2))
    assert read_meta(good)["handJoints3D"].shape == (21, 3)
    evil = tmp_path / "evil.pkl"
    evil.write_bytes(pickle.dumps({"handJoints3D": _Evil()}, protocol=2))
    with pytest.raises(H2RError, match="refusing to load"):
        read_meta(evil)
