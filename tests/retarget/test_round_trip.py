"""Round trip: keypoints made from a robot's own frames retarget back to that motion (issue 3)."""

from __future__ import annotations

import pytest
from retarget_checks import check_round_trip


@pytest.mark.parametrize("mode", ["trajectory", "per-frame"])
def test_round_trip_panda_allegro_from_urdfs(mode, panda_allegro_model, smooth_qs):
    check_round_trip(*panda_allegro_model, smooth_qs, mode)
