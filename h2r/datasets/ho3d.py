"""HO-3D (v2 and v3): one sequence folder (``<root>/train/<SEQ>/``) as a hand clip.

Layout (shreyashampali/ho3d; facts in reference/datasets.md): ``rgb/<id>.png`` (v2) or ``.jpg``
(v3), ``depth/<id>.png`` (3-channel; metres = (R + 256 G) * 0.00012498664727900177),
``meta/<id>.pkl`` (Python pickles with ``handJoints3D`` (21, 3) and ``camMat`` (3, 3)). HO-3D
coordinates are OpenGL camera coordinates (the hand is at -z): they become OpenCV with
``diag(1, -1, -1)``. Its joints are in MANO order with the tips appended; ``MANO_TO_MEDIAPIPE``
reorders them. Frames without a 21-joint annotation (``handJoints3D`` None, or only the root as in
the evaluation split) become NaN. The hand is always a right hand. HO-3D stores no frame rate;
30 fps is assumed. HO-3D's segmentation images are not read, so the clip has no hand mask.

The meta pickles are read with an unpickler that only rebuilds numpy arrays and plain Python
containers; anything else in them is refused.
"""

from __future__ import annotations

import importlib
import os
import pickle
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from h2r.errors import H2RError
from h2r.formats.hand_clip import HandClip

HO3D_FPS = 30.0
DEPTH_SCALE_M = 0.00012498664727900177  # per unit of (R + 256 G)
T_OPENCV_OPENGL = np.diag([1.0, -1.0, -1.0])
MANO_TO_MEDIAPIPE = [0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20]
_PICKLE_GLOBALS = {  # (module, name) an HO-3D meta pickle may reference -> where it lives now
    ("numpy.core.multiarray", "_reconstruct"): ("numpy._core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"): ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"): ("numpy._core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"): ("numpy._core.multiarray", "scalar"),
    ("numpy", "ndarray"): ("numpy", "ndarray"),
    ("numpy", "dtype"): ("numpy", "dtype"),
    ("_codecs", "encode"): ("_codecs", "encode"),  # bytes in protocol-2 pickles written by Python 3
}


def is_ho3d_sequence_dir(path: str | os.PathLike) -> bool:
    """Whether ``path`` looks like an HO-3D sequence folder (rgb/, depth/ and meta/*.pkl)."""
    path = Path(path)
    return all((path / name).is_dir() for name in ("rgb", "depth", "meta")) and any(
        (path / "meta").glob("*.pkl"))


def load_ho3d(sequence_dir: str | os.PathLike, fps: float = HO3D_FPS) -> HandClip:
    """Load an HO-3D sequence folder: keypoints (OpenCV frame, MediaPipe order), RGB, depth, K, text."""
    sequence_dir = Path(sequence_dir)
    if not is_ho3d_sequence_dir(sequence_dir):
        raise H2RError(f"{sequence_dir}: not an HO-3D sequence folder (needs rgb/, depth/ and meta/*.pkl)")
    frame_ids = sorted(path.stem for path in (sequence_dir / "meta").glob("*.pkl"))
    keypoints, rgb, depth, cameras, names, root_only = [], [], [], [], set(), 0
    for frame_id in frame_ids:
        meta = read_meta(sequence_dir / "meta" / f"{frame_id}.pkl")
        root_only += np.shape(meta.get("handJoints3D")) == (3,)
        keypoints.append(_keypoints_opencv(meta.get("handJoints3D")))
        if meta.get("camMat") is not None:
            cameras.append(np.asarray(meta["camMat"], dtype=np.float64))
        if meta.get("objName"):
            names.add(str(meta["objName"]))
        rgb.append(_read_rgb(sequence_dir, frame_id))
        depth.append(_read_depth(sequence_dir / "depth" / f"{frame_id}.png"))
    if not cameras:
        raise H2RError(f"{sequence_dir}: no meta file has camMat (the camera intrinsics)")
    if any(not np.allclose(K, cameras[0]) for K in cameras):
        raise H2RError(f"{sequence_dir}: camMat changes between frames; load one camera's sequence")
    if root_only and np.isnan(keypoints).all():
        raise H2RError(f"{sequence_dir}: only the wrist is annotated (HO-3D's evaluation split); "
                       "use a sequence from the train split")
    rgb_array = np.stack(rgb)
    name = names.pop().split("_", 1)[-1].replace("_", " ") if len(names) == 1 else "object"
    try:
        return HandClip(keypoints=np.stack(keypoints), fps=fps, K=cameras[0], image_size=rgb_array.shape[1:3],
                        rgb=rgb_array, depth=np.stack(depth), side="right",
                        text=f"a right hand manipulates the {name}")
    except H2RError as exc:
        raise H2RError(f"{sequence_dir}: {exc}") from None


class _ArrayUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in _PICKLE_GLOBALS:
            raise pickle.UnpicklingError(f"refusing to load {module}.{name}")
        module, name = _PICKLE_GLOBALS[(module, name)]
        return getattr(importlib.import_module(module), name)


def read_meta(path: Path) -> dict:
    """An HO-3D meta pickle as a dict, rebuilding only numpy arrays and plain containers."""
    try:
        with open(path, "rb") as file:
            meta = _ArrayUnpickler(file, encoding="latin1").load()
    except (OSError, EOFError, pickle.UnpicklingError, ValueError, TypeError, KeyError, IndexError, AttributeError,
            OverflowError, MemoryError) as exc:  # what garbage bytes make the unpickler raise
        raise H2RError(f"{path}: not a readable HO-3D meta file ({exc})") from None
    if not isinstance(meta, dict):
        raise H2RError(f"{path}: an HO-3D meta file holds a dict, got {type(meta).__name__}")
    return meta


def _keypoints_opencv(joints_gl: Any) -> np.ndarray:
    """(21, 3) OpenCV-frame joints in MediaPipe order; NaN when the frame has no 21-joint annotation."""
    if joints_gl is None or np.asarray(joints_gl).shape != (21, 3):
        return np.full((21, 3), np.nan)
    return (np.asarray(joints_gl, dtype=np.float64) @ T_OPENCV_OPENGL.T)[MANO_TO_MEDIAPIPE]


def _read_rgb(sequence_dir: Path, frame_id: str) -> np.ndarray:
    for suffix in (".png", ".jpg"):
        path = sequence_dir / "rgb" / f"{frame_id}{suffix}"
        if path.is_file():
            image = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if image is None:
                raise H2RError(f"{path}: not a readable image")
            return np.ascontiguousarray(image[..., ::-1])
    raise H2RError(f"{sequence_dir / 'rgb'}: no {frame_id}.png or {frame_id}.jpg for meta/{frame_id}.pkl")


def _read_depth(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)  # BGR
    if image is None:
        raise H2RError(f"{path}: missing or not a readable image")
    units = image[..., 2].astype(np.float32) + image[..., 1].astype(np.float32) * 256.0
    return units * np.float32(DEPTH_SCALE_M)
