"""retarget: 21-point hand keypoint clips to arm + hand joint trajectories (Pinocchio + CasADi/IPOPT).

Public API (imported on first use, so ``retarget.errors`` stays light for the CLI):
``Retargeter``, ``RetargetResult``, ``RetargetSpec``, ``RetargetConfig``, ``CasadiKinematics``,
``palm_poses``, ``mirror_keypoints``, ``keypoints_from_robot``, ``RetargetError``.
"""

from __future__ import annotations

import importlib

from retarget.errors import RetargetError

_EXPORTS = {
    "Retargeter": "retarget.retargeter", "RetargetResult": "retarget.retargeter",
    "RetargetSpec": "retarget.spec", "RetargetConfig": "retarget.spec",
    "CasadiKinematics": "retarget.kinematics", "palm_poses": "retarget.hand_frame",
    "mirror_keypoints": "retarget.hand_frame", "keypoints_from_robot": "retarget.synthetic",
}

__all__ = ["RetargetError", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'retarget' has no attribute {name!r}")
