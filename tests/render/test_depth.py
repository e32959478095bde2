"""The depth-to-image encoding: round trip, ordering, invalid depth."""

from __future__ import annotations

import numpy as np
import pytest

from render import RenderError
from render.depth import FAR_M, NEAR_M, decode_depth, encode_depth


def test_round_trip_within_half_a_code() -> None:
    depth = np.random.default_rng(0).uniform(NEAR_M, FAR_M, size=(4, 16, 24)).astype(np.float32)
    image = encode_depth(depth)
    assert image.shape == (4, 16, 24, 3) and image.dtype == np.uint8
    assert np.all(image[..., 0] == image[..., 2])
    step = (FAR_M - NEAR_M) / 254
    assert np.abs(decode_depth(image) - depth).max() <= step / 2 + 1e-6


def test_nearer_is_brighter_and_invalid_is_black() -> None:
    depth = np.array([[0.0, np.nan, -1.0, NEAR_M, 1.0, FAR_M, 10.0, 0.01]], dtype=np.float32)
    code = encode_depth(depth)[..., 0][0]
    assert list(code[:3]) == [0, 0, 0]
    assert code[3] == 255 and code[5] == 1 and code[6] == 1 and code[7] == 255
    assert code[3] > code[4] > code[5]
    decoded = decode_depth(encode_depth(depth))[0]
    assert list(decoded[:3]) == [0, 0, 0] and decoded[6] == pytest.approx(FAR_M)


def test_custom_range_and_bad_input() -> None:
    depth = np.full((2, 3), 0.5, np.float32)
    assert decode_depth(encode_depth(depth, 0.2, 0.8), 0.2, 0.8) == pytest.approx(depth, abs=0.6 / 254)
    with pytest.raises(RenderError, match="near < far"):
        encode_depth(depth, 1.0, 0.5)
    with pytest.raises(RenderError, match=r"\(\.\.\., H, W, 3\)"):
        decode_depth(depth)
