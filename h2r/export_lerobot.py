"""Converted clips → a LeRobotDataset v3.0 folder (layout: reference/datasets.md, §5).

One episode per clip, in clip-id order. The camera stream ``observation.images.main`` is the clip's
``robot_video.mp4`` (world model) when every clip has one, else its ``composite.mp4`` (rendered robot
over the hand-free scene); ``meta/info.json`` says which under ``h2r.video_source``. Each episode's mp4
is copied as is (one video file per episode, no re-encoding). ``observation.state`` is the retargeted
``q`` (T, nq) and ``action`` the next frame's ``q`` (the joint target; the last frame repeats). Camera
intrinsics and ``T_cam_base`` per episode go to ``meta/h2r_calibration.json``, since LeRobot stores none.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from h2r import __version__
from h2r.batch import verify_clip
from h2r.errors import H2RError
from h2r.formats.trajectory import Trajectory, load_trajectory
from h2r.formats.video import even_size
from h2r.io import atomic_dir, load_json, save_json

VIDEO_KEY = "observation.images.main"
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"


@dataclass(frozen=True)
class _Clip:
    clip_id: str
    folder: Path
    trajectory: Trajectory
    meta: dict[str, Any]  # streams/meta.json


def _parquet():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise H2RError("writing LeRobot datasets needs pyarrow; pip install 'h2r[lerobot]'") from None
    return pa, pq


def converted_clips(out_dir: str | os.PathLike) -> tuple[list[Path], list[str]]:
    """(valid clip folders in ``out_dir`` or ``out_dir`` itself, one line per invalid folder skipped)."""
    out_dir = Path(out_dir)
    if (out_dir / "report.json").is_file():
        candidates = [out_dir]
    else:
        candidates = sorted(p for p in out_dir.iterdir() if (p / "report.json").is_file()) if out_dir.is_dir() else []
    valid, skipped = [], []
    for folder in candidates:
        problem = verify_clip(folder, expect_video=False)
        if problem:
            skipped.append(f"{folder.name}: {problem}")
        else:
            valid.append(folder)
    if not valid:
        raise H2RError(f"{out_dir}: no converted clips (folders with report.json); run `h2r convert-batch` first")
    return valid, skipped


def _load(folder: Path) -> _Clip:
    meta = load_json(folder / "streams" / "meta.json")
    if not isinstance(meta, dict) or not isinstance(meta.get("image_size"), list):
        raise H2RError(f"{folder / 'streams' / 'meta.json'}: not a streams meta.json (no image_size); convert the "
                       "clip again")
    return _Clip(folder.name, folder, load_trajectory(folder / "trajectory.npz"), meta)


def _check_alike(clips: list[_Clip]) -> None:
    first = clips[0]
    for clip in clips[1:]:
        for what, a, b in (("joint names", clip.trajectory.joint_names, first.trajectory.joint_names),
                           ("fps", clip.trajectory.fps, first.trajectory.fps),
                           ("image size", clip.meta["image_size"], first.meta["image_size"])):
            if a != b:
                raise H2RError(f"clips {first.clip_id} and {clip.clip_id} differ in {what} ({b} vs {a}); one dataset "
                               "needs one robot, fps and size: export them separately or convert with --size")


def _episode_rows(clip: _Clip, episode: int, first_index: int, task_index: int) -> dict[str, list]:
    q = clip.trajectory.q.astype(np.float32)  # (T, nq)
    n = len(q)
    return {"observation.state": list(q), "action": list(np.concatenate([q[1:], q[-1:]])),
            "timestamp": list((np.arange(n) / clip.trajectory.fps).astype(np.float32)),
            "frame_index": list(range(n)), "episode_index": [episode] * n,
            "index": list(range(first_index, first_index + n)), "task_index": [task_index] * n}


def _text(clip: _Clip) -> str:
    return str(clip.meta.get("provenance", {}).get("text", ""))


def _tasks_table(pa: Any, tasks: list[str]) -> Any:
    """``meta/tasks.parquet``: column ``task_index``, with ``task`` as the pandas index (as LeRobot writes it)."""
    pandas_meta = {"index_columns": ["task"], "column_indexes": [], "creator": {"library": "pyarrow"},
                   "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                                "numpy_type": "int64", "metadata": None},
                               {"name": "task", "field_name": "task", "pandas_type": "unicode",
                                "numpy_type": "object", "metadata": None}]}
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})


def _stats(values: np.ndarray) -> dict[str, list]:
    return {"min": values.min(0).tolist(), "max": values.max(0).tolist(), "mean": values.mean(0).tolist(),
            "std": values.std(0).tolist(), "count": [len(values)]}


def _info(clips: list[_Clip], tasks: list[str], total_frames: int, video_source: str) -> dict[str, Any]:
    trajectory, (H, W) = clips[0].trajectory, even_size(*clips[0].meta["image_size"])  # as the mp4s are written
    fps = trajectory.fps
    vector = {"dtype": "float32", "shape": [len(trajectory.joint_names)], "names": list(trajectory.joint_names),
              "fps": fps}
    scalar = {"dtype": "int64", "shape": [1], "names": None, "fps": fps}
    return {
        "codebase_version": "v3.0", "robot_type": trajectory.robot, "fps": int(fps) if fps.is_integer() else fps,
        "total_episodes": len(clips), "total_frames": total_frames, "total_tasks": len(tasks),
        "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": 100, "video_files_size_in_mb": 200,
        "data_path": DATA_PATH, "video_path": VIDEO_PATH, "splits": {"train": f"0:{len(clips)}"},
        "features": {
            VIDEO_KEY: {"dtype": "video", "shape": [H, W, 3], "names": ["height", "width", "channels"],
                        "info": {"video.height": H, "video.width": W, "video.codec": "h264",
                                 "video.pix_fmt": "yuv420p", "video.is_depth_map": False, "video.fps": fps,
                                 "video.channels": 3, "has_audio": False}},
            "observation.state": vector, "action": vector,
            "timestamp": {"dtype": "float32", "shape": [1], "names": None, "fps": fps},
            "frame_index": scalar, "episode_index": scalar, "index": scalar, "task_index": scalar},
        "h2r": {"version": __version__, "video_source": video_source,
                "action": "next frame's retargeted joint positions (last frame repeated)"},
    }


def export_lerobot(out_dir: str | os.PathLike, dataset_dir: str | os.PathLike,
                   overwrite: bool = False) -> dict[str, Any]:
    """Write the converted clips in ``out_dir`` as a LeRobotDataset v3.0 at ``dataset_dir``; a summary."""
    pa, pq = _parquet()
    folders, skipped = converted_clips(out_dir)
    clips = [_load(folder) for folder in folders]
    _check_alike(clips)
    video_source = "robot_video" if all((c.folder / "robot_video.mp4").is_file() for c in clips) else "composite"
    tasks = sorted({_text(c) for c in clips})
    columns: dict[str, list] = {}
    episodes, calibration, start = [], [], 0
    with atomic_dir(dataset_dir, overwrite=overwrite) as tmp:
        for episode, clip in enumerate(clips):
            text = _text(clip)
            rows = _episode_rows(clip, episode, start, tasks.index(text))
            for key, values in rows.items():
                columns.setdefault(key, []).extend(values)
            chunk, file = divmod(episode, CHUNKS_SIZE)
            video = tmp / VIDEO_PATH.format(video_key=VIDEO_KEY, chunk_index=chunk, file_index=file)
            video.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(clip.folder / f"{video_source}.mp4", video)
            n = len(rows["index"])
            episodes.append({"episode_index": episode, "tasks": [text], "length": n, "data/chunk_index": 0,
                             "data/file_index": 0, "dataset_from_index": start, "dataset_to_index": start + n,
                             f"videos/{VIDEO_KEY}/chunk_index": chunk, f"videos/{VIDEO_KEY}/file_index": file,
                             f"videos/{VIDEO_KEY}/from_timestamp": 0.0,
                             f"videos/{VIDEO_KEY}/to_timestamp": n / clip.trajectory.fps,
                             "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
            calibration.append({"episode_index": episode, "clip_id": clip.clip_id, "K": clip.meta["K"],
                                "T_cam_base": clip.trajectory.T_cam_base.tolist()})
            start += n
        (tmp / "data" / "chunk-000").mkdir(parents=True)
        pq.write_table(pa.table(columns), tmp / DATA_PATH.format(chunk_index=0, file_index=0))
        (tmp / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
        pq.write_table(pa.Table.from_pylist(episodes), tmp / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
        pq.write_table(_tasks_table(pa, tasks), tmp / "meta" / "tasks.parquet")
        save_json(tmp / "meta" / "info.json", _info(clips, tasks, start, video_source))
        save_json(tmp / "meta" / "stats.json", {key: _stats(np.stack(columns[key]))
                                                 for key in ("observation.state", "action")})
        save_json(tmp / "meta" / "h2r_calibration.json", {"video_key": VIDEO_KEY, "episodes": calibration})
    return {"dataset": str(dataset_dir), "episodes": len(clips), "frames": start, "video_source": video_source,
            "clips": [c.clip_id for c in clips], "skipped": skipped}
