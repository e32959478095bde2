"""The scene of a simulated human clip: what is needed to render it again with a robot in the hand's place.

A simulated human clip (``h2r humansim``) is a hand clip ``.npz`` that also holds, under these names:

- ``scene_xml`` 0-d unicode: the world as MJCF without the hand (table, lights, the objects as free bodies
  named ``scene/<object name>``, at their frame-0 poses). Its world frame is the frame of the clip's
  ``T_world_cam``; the table top is the plane z = 0.
- ``object_names`` (N,) unicode: the objects, in the order of the pose and segmentation arrays.
- ``T_world_object`` (T, N, 4, 4) float64: each object's pose per frame.
- ``object_seg`` (T, H, W) uint8: which object each pixel of the human video shows, ``k + 1`` for object k,
  0 for anything else (the table, the hand in front of an object).
- ``task`` 0-d unicode: the scripted task (one of ``h2r.sim.humansim.TASKS``).

The objects that move in a clip (`SceneTruth.moved`) are derived from the poses, never stored.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip
from h2r.io import load_npz, save_npz

SCENE_KEYS = ("scene_xml", "object_names", "T_world_object", "object_seg", "task")
MOVED_TRANSLATION_M = 0.01  # an object moved when its origin leaves its frame-0 place by more than this ...
MOVED_ROTATION_RAD = 0.1  # ... or turns by more than this


@dataclass(frozen=True, eq=False)
class SceneTruth:
    """The objects and the hand-free world of a simulated human clip (shapes in the module docstring)."""

    scene_xml: str
    object_names: tuple[str, ...]
    T_world_object: np.ndarray  # (T, N, 4, 4)
    object_seg: np.ndarray  # (T, H, W) uint8, k + 1 = object k
    task: str

    def __post_init__(self) -> None:
        poses = np.asarray(self.T_world_object, dtype=np.float64)
        names = tuple(str(n) for n in self.object_names)
        if poses.ndim != 4 or poses.shape[1:] != (len(names), 4, 4):
            raise H2RError(f"T_world_object must have shape (T, {len(names)}, 4, 4) for {len(names)} object names, "
                           f"got {poses.shape}")
        if not np.isfinite(poses).all() or not np.allclose(poses[..., 3, :], (0.0, 0.0, 0.0, 1.0)):
            raise H2RError("T_world_object must hold finite rigid transforms with last row (0, 0, 0, 1)")
        seg = np.asarray(self.object_seg)
        if seg.ndim != 3 or seg.dtype != np.uint8 or seg.shape[0] != poses.shape[0]:
            raise H2RError(f"object_seg must be uint8 of shape ({poses.shape[0]}, H, W), got {seg.dtype} {seg.shape}")
        if seg.max(initial=0) > len(names):
            raise H2RError(f"object_seg holds id {int(seg.max())} but the clip has {len(names)} objects")
        if "<mujoco" not in self.scene_xml:
            raise H2RError("scene_xml is not MJCF (no <mujoco> element)")
        object.__setattr__(self, "T_world_object", poses)
        object.__setattr__(self, "object_names", names)
        object.__setattr__(self, "object_seg", seg)

    @property
    def num_frames(self) -> int:
        return int(self.T_world_object.shape[0])

    @property
    def moved(self) -> np.ndarray:
        """(N,) bool: objects that leave their frame-0 pose during the clip."""
        start, poses = self.T_world_object[:1], self.T_world_object
        shift_m = np.linalg.norm(poses[..., :3, 3] - start[..., :3, 3], axis=-1).max(axis=0)
        relative = np.einsum("tnji,tnjk->tnik", start[..., :3, :3], poses[..., :3, :3])
        cos = np.clip((np.trace(relative, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
        turn_rad = np.arccos(cos).max(axis=0)
        return (shift_m > MOVED_TRANSLATION_M) | (turn_rad > MOVED_ROTATION_RAD)


def scene_truth_arrays(truth: SceneTruth) -> dict[str, Any]:
    """The arrays that `save_hand_clip` output gains for a simulated clip (module docstring names)."""
    return {"scene_xml": np.array(truth.scene_xml), "object_names": np.array(truth.object_names),
            "T_world_object": truth.T_world_object, "object_seg": truth.object_seg, "task": np.array(truth.task)}


def save_simulated_clip(path: str | os.PathLike, clip: HandClip, truth: SceneTruth) -> None:
    """Write a hand clip with its scene truth atomically, as one ``.npz``."""
    from h2r.formats.hand_clip import hand_clip_arrays

    check_matches(clip, truth, path)
    save_npz(path, {**hand_clip_arrays(clip), **scene_truth_arrays(truth)})


def load_scene_truth(path: str | os.PathLike, clip: HandClip | None = None) -> SceneTruth:
    """The scene truth of a simulated human clip ``.npz``; a one-line `H2RError` when it has none or it does
    not match ``clip``."""
    arrays = load_npz(path, only=SCENE_KEYS)  # not the clip's frames
    missing = [k for k in SCENE_KEYS if k not in arrays]
    if missing:
        raise H2RError(f"{path}: not a simulated human clip, it has no {', '.join(missing)}; only clips made by "
                       "`h2r humansim` carry the object poses and scene that scoring needs")
    try:
        truth = SceneTruth(scene_xml=_text(arrays["scene_xml"], "scene_xml"),
                           object_names=tuple(np.asarray(arrays["object_names"]).reshape(-1).tolist()),
                           T_world_object=arrays["T_world_object"], object_seg=arrays["object_seg"],
                           task=_text(arrays["task"], "task"))
    except H2RError as exc:
        raise H2RError(f"{path}: {exc}") from None
    if clip is not None:
        check_matches(clip, truth, path)
    return truth


def check_matches(clip: HandClip, truth: SceneTruth, path: str | os.PathLike) -> None:
    """Raise when the scene truth's frames or image size differ from the clip's."""
    expected = (clip.num_frames, *clip.image_size)
    if truth.object_seg.shape != expected:
        raise H2RError(f"{path}: object_seg has shape {truth.object_seg.shape} but the clip is "
                       f"{expected[0]} frames of {expected[1]}x{expected[2]}")


def _text(value: np.ndarray, name: str) -> str:
    value = np.asarray(value)
    if value.dtype.kind != "U" or value.size != 1:
        raise H2RError(f"{name} must be a single string, got {value.dtype} of shape {value.shape}")
    return str(value.reshape(()))
