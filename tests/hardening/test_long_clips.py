"""Long clips in bounded memory: windowed retargeting joins like the whole-clip solve; streamed writers write
what the in-memory writers write."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from h2r.formats.hand_clip import load_hand_clip
from h2r.robots import load_robot
from h2r.stages.retargeting import default_config, keypoints_in_first_camera, retarget_clip, retargeter_for
from retarget.hand_frame import palm_poses
from retarget.spec import SEAM_FRAMES
from retarget.targets import hand_targets
from retarget.trajectory import _second_difference, windows

EXAMPLE_PATH = Path(__file__).resolve().parents[2] / "examples" / "hand_clip.npz"
ROBOT = "panda_inspire"


def ping_pong(num_frames: int, length: int) -> np.ndarray:
    """Frame indices 0, 1, ..., length-1, length-2, ..., 1, 0, 1, ... (a clip looped without jumps)."""
    return np.resize(np.r_[np.arange(length), np.arange(length - 2, 0, -1)], num_frames)


@pytest.mark.parametrize("num_frames,window,overlap", [(60, 36, 14), (100, 30, 10), (241, 240, 60), (5, 240, 60)])
def test_windows_cover_the_clip_each_held_on_the_kept_solution(num_frames, window, overlap):
    spans = windows(num_frames, window, overlap)
    assert spans[0][0] == 0 and spans[0][2] == 0 and spans[-1][1] == num_frames
    done = 0
    for start, stop, fixed in spans:
        assert stop - start == min(window, num_frames)
        assert start + fixed == done  # held frames are exactly those kept so far
        assert done == 0 or fixed >= SEAM_FRAMES
        done = num_frames if stop == num_frames else stop - overlap
    assert done == num_frames


@pytest.fixture(scope="module")
def whole_and_windowed():
    """A 60-frame clip retargeted whole and in three windows of 36 frames (14 of overlap)."""
    example = load_hand_clip(EXAMPLE_PATH)
    index = ping_pong(60, example.num_frames)
    clip = dataclasses.replace(example, keypoints=example.keypoints[index], rgb=None, depth=None, hand_mask=None,
                               T_world_cam=example.T_world_cam[index])
    config = default_config(load_robot(ROBOT))
    whole, whole_result = retarget_clip(clip, ROBOT, config=dataclasses.replace(config, window_frames=60, window_overlap=0))
    windowed, windowed_result = retarget_clip(clip, ROBOT, T_cam_base=whole.T_cam_base, config=dataclasses.replace(
        config, window_frames=36, window_overlap=14))
    return clip, whole, whole_result, windowed, windowed_result


def test_windowed_retargeting_matches_the_whole_clip_solve(whole_and_windowed):
    clip, whole, whole_result, windowed, windowed_result = whole_and_windowed
    assert whole_result.report["ipopt"]["windows"] == 1 and windowed_result.report["ipopt"]["windows"] == 3
    # Measured: 0.0079 rad at most (a finger joint), objective 1.3e-4 above, wrist error equal to 1e-6 mm.
    assert np.abs(windowed.q - whole.q).max() < 0.02
    retargeter = retargeter_for(ROBOT)
    keypoints = keypoints_in_first_camera(clip)
    T_cam_palm, valid = palm_poses(keypoints, clip.side)
    targets = hand_targets(keypoints, T_cam_palm, valid, whole.T_cam_base, retargeter.spec, retargeter.config,
                           retargeter.config.hand_scale or retargeter.spec.hand_scale)
    params, D = retargeter.objective.params(targets), _second_difference(len(whole.q))
    cost_whole = retargeter.trajectory._objective(whole.q, params, D)[0]
    cost_windowed = retargeter.trajectory._objective(windowed.q, params, D)[0]
    assert abs(cost_windowed - cost_whole) < 1e-3 * cost_whole
    wrist = [r.report["wrist_pos_err_mm"]["mean"] for r in (whole_result, windowed_result)]
    assert abs(wrist[1] - wrist[0]) < 0.01


def test_windowed_retargeting_has_no_jump_at_the_seams(whole_and_windowed):
    _, whole, _, windowed, _ = whole_and_windowed
    seams = [start + fixed for start, _, fixed in windows(60, 36, 14)[1:]]
    acceleration = {name: np.abs(np.diff(t.q, 2, axis=0)) for name, t in (("whole", whole), ("windowed", windowed))}
    for seam in seams:  # second differences centred on the frames either side of the seam
        around = slice(seam - 2, seam + 1)
        # Measured: equal to the whole solve's to 2e-7 rad/frame^2 (both some 0.026).
        assert np.abs(acceleration["windowed"][around] - acceleration["whole"][around]).max() < 1e-3


def _bundle(num_frames: int, H: int = 12, W: int = 20, static_frames: int = 1, seed: int = 0):
    from h2r.formats.streams import StreamsBundle

    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.3, 2.0, (num_frames, H, W)).astype(np.float32) * (rng.random((num_frames, H, W)) > 0.3)
    return StreamsBundle(static_rgb=rng.integers(0, 256, (static_frames, H, W, 3), dtype=np.uint8),
                         scene_depth=rng.uniform(0.5, 2, (static_frames, H, W)).astype(np.float32),
                         robot_rgb=rng.integers(0, 256, (num_frames, H, W, 3), dtype=np.uint8), robot_depth=depth,
                         eef_depth=depth * (rng.random(depth.shape) > 0.5),
                         robot_seg=rng.integers(-1, 5, (num_frames, H, W)).astype(np.int16), meta={"fps": 16.0})


def _members(path: Path) -> dict[str, tuple[int, int]]:
    import zipfile

    with zipfile.ZipFile(path) as archive:
        return {i.filename: (i.CRC, i.compress_size) for i in archive.infolist()}


@pytest.mark.parametrize("static_frames", [1, 23])
def test_streamed_streams_are_the_in_memory_writers_files(tmp_path, static_frames):
    import dataclasses as dc

    from h2r.formats.streams import STREAMS, StreamsWriter, load_streams, save_streams
    from h2r.stages.static_context import chunks

    bundle = _bundle(23, static_frames=static_frames)
    save_streams(tmp_path / "whole", bundle)
    with StreamsWriter(tmp_path / "chunked", 23, (12, 20), static_frames, bundle.meta) as writer:
        for frames in chunks(23, 5):
            static = slice(None) if static_frames == 1 else frames
            writer.append(dc.replace(bundle, static_rgb=bundle.static_rgb[static], scene_depth=bundle.scene_depth[static],
                                     **{n: getattr(bundle, n)[frames] for n in STREAMS if n.startswith(("robot", "eef"))}))
    for name in STREAMS:
        assert _members(tmp_path / "whole" / f"{name}.npz") == _members(tmp_path / "chunked" / f"{name}.npz")
        with np.load(tmp_path / "chunked" / f"{name}.npz") as data:  # numpy's own reader, against the source
            assert np.array_equal(data[name], getattr(bundle, name))
    assert (tmp_path / "whole" / "meta.json").read_text() == (tmp_path / "chunked" / "meta.json").read_text()
    assert (tmp_path / "whole" / "preview.mp4").read_bytes() == (tmp_path / "chunked" / "preview.mp4").read_bytes()
    assert load_streams(tmp_path / "chunked").num_frames == 23


def test_a_streamed_writer_that_fails_or_falls_short_leaves_nothing(tmp_path):
    from h2r.errors import H2RError
    from h2r.formats.streams import StreamsWriter
    from h2r.formats.video import Mp4Writer

    bundle = _bundle(6)
    with pytest.raises(H2RError, match="got 6 of its 7 frames"):
        with StreamsWriter(tmp_path / "short", 7, (12, 20), 1, bundle.meta) as writer:
            writer.append(bundle)
    with pytest.raises(RuntimeError):
        with Mp4Writer(tmp_path / "video.mp4", 16.0) as video:
            video.append(bundle.robot_rgb)
            raise RuntimeError("stopped")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("compressed", [True, False])
def test_frames_on_disk_read_what_loading_reads(tmp_path, compressed):
    from h2r.formats.hand_clip import hand_clip_arrays, load_hand_clip
    from h2r.io import DiskFrames, save_npz

    example = load_hand_clip(EXAMPLE_PATH)
    save_npz(tmp_path / "clip.npz", hand_clip_arrays(example), compressed=compressed)
    lazy = load_hand_clip(tmp_path / "clip.npz", frames_on_disk=True)
    for name in ("rgb", "depth", "hand_mask"):
        frames = getattr(lazy, name)
        assert isinstance(frames, DiskFrames) and frames.shape == getattr(example, name).shape
        assert np.array_equal(frames[7:19], getattr(example, name)[7:19]) and np.array_equal(frames[-1], getattr(example, name)[-1])
        assert np.array_equal(np.asarray(frames), getattr(example, name))


def test_a_short_clip_converts_as_the_in_memory_stages_render_it(tmp_path):
    from h2r.formats.hand_clip import save_hand_clip
    from h2r.formats.streams import STREAMS, load_streams
    from h2r.formats.trajectory import load_trajectory
    from h2r.formats.video import read_mp4, write_mp4
    from h2r.overlay import overlay_video
    from h2r.pipeline import ConvertConfig, convert, display_size
    from h2r.stages.conditions import composite_video, render_stage

    example = load_hand_clip(EXAMPLE_PATH)
    clip = dataclasses.replace(example, keypoints=example.keypoints[:20], rgb=example.rgb[:20, ::2, ::2],
                               depth=example.depth[:20, ::2, ::2], hand_mask=example.hand_mask[:20, ::2, ::2],
                               T_world_cam=example.T_world_cam[:20], K=example.K / np.array([[2], [2], [1]]),
                               image_size=(120, 208))
    save_hand_clip(tmp_path / "clip.npz", clip)
    convert(tmp_path / "clip.npz", tmp_path / "out", ConvertConfig(generate=False))
    bundle = render_stage(load_trajectory(tmp_path / "out" / "trajectory.npz"), load_hand_clip(tmp_path / "clip.npz"))
    streamed = load_streams(tmp_path / "out" / "streams")
    for name in STREAMS:
        assert np.array_equal(getattr(streamed, name), np.broadcast_to(getattr(bundle, name), getattr(streamed, name).shape))
    for name, video in (("composite", composite_video(bundle)), ("overlay", overlay_video(clip, bundle))):
        write_mp4(tmp_path / f"{name}.mp4", display_size(video), clip.fps)
        assert np.array_equal(read_mp4(tmp_path / "out" / f"{name}.mp4")[0], read_mp4(tmp_path / f"{name}.mp4")[0])
