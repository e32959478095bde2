"""How the default U-Net draws the rendered robot: its opacity and relighting there, and the contrast that results.

On held-out robot clips (`h2r prepare`'s, the model given each clip's ``carry_rgb`` as `h2r eval` and `convert` do,
first window), the head's last sampling step is read on the pixels where the robot is rendered: the robot opacity
``a_robot``, the per-pixel relight gain (``2 sigmoid``, 1 = unchanged) and offset (``tanh``, [-1, 1] units), as
`worldmodel.unet` composes them. The contrast is the standard deviation of the grey levels on the pixels where both
the evaluated clips' robot and ``--mask-data``'s (the logged robot of the ground truth) are drawn, in the model's
video, the ground truth and the render. Writes ``benchmarks/results/robot_appearance.json``:

    python benchmarks/robot_appearance.py --model checkpoints/default --data data/eval/test_clips_nominal \\
        --mask-data data/eval/test_clips_logged [--every 8]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from worldmodel.checkpoint import load_checkpoint, resolve
from worldmodel.data import to_unit_range
from worldmodel.sample import generate
from worldmodel.unet import ROBOT_GAIN, ROBOT_OFFSET, relight_params, robot_drawn, robot_opacity

RESULTS = Path(__file__).resolve().parent / "results" / "robot_appearance.json"
MIN_PX = 50  # clips with fewer rendered-robot pixels in the window are left out


def head_output(model: torch.nn.Module, conditions: dict[str, np.ndarray]) -> tuple[np.ndarray, torch.Tensor]:
    """The sampled video and the U-Net head's raw output (T, channels, H, W) at the last sampling step."""
    caught = []
    hook = model.head.register_forward_hook(lambda _module, _inputs, out: caught.append(out.detach()))
    try:
        video = generate(model, conditions, seed=0)
    finally:
        hook.remove()
    return video, caught[-1]


def clip_appearance(model: torch.nn.Module, path: Path, mask_path: Path, frames: int) -> dict[str, float] | None:
    clip, logged = np.load(path), np.load(mask_path)
    conditions = {key: clip[key][:frames] for key in ("robot_rgb", "eef_depth", "scene_depth")}
    conditions["static_rgb"] = clip["carry_rgb"][:frames]
    video, out = head_output(model, conditions)
    drawn = robot_drawn(to_unit_range(conditions["robot_rgb"]).transpose(0, 1))  # (T, 1, H, W)
    mask = drawn[:, 0].bool()
    if mask.sum() < MIN_PX:
        return None
    opacity = robot_opacity(out, drawn)[:, 0][mask]
    gain, offset = (x.permute(0, 2, 3, 1)[mask] for x in relight_params(out[:, ROBOT_GAIN], out[:, ROBOT_OFFSET]))
    both = (mask & robot_drawn(to_unit_range(logged["robot_rgb"][:frames]).transpose(0, 1))[:, 0].bool()).numpy()
    grey = {name: frames_rgb[:frames].astype(float).mean(axis=-1)[both]
            for name, frames_rgb in (("model", video), ("truth", clip["video"]), ("render", clip["robot_rgb"]))}
    return {"opacity": float(opacity.mean()), "gain": float(gain.mean()), "offset": float(offset.mean()),
            **{f"contrast_{name}": float(values.std()) for name, values in grey.items()}}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default="checkpoints/default")
    p.add_argument("--data", required=True, help="held-out clips (h2r prepare, with carry_rgb)")
    p.add_argument("--mask-data", required=True, help="the same clips with the logged robot (ground truth's)")
    p.add_argument("--every", type=int, default=8, help="score every N-th clip (default 8)")
    p.add_argument("--frames", type=int, default=9, help="the model's window (default 9)")
    p.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = p.parse_args()
    model = load_checkpoint(resolve(args.model))
    rows = {}
    for path in sorted(Path(args.data).glob("*.npz"))[::args.every]:
        row = clip_appearance(model, path, Path(args.mask_data) / path.name, args.frames)
        if row is not None:
            rows[path.stem] = row
            print(path.stem, {key: round(value, 3) for key, value in row.items()}, flush=True)
    mean = {key: float(np.mean([row[key] for row in rows.values()])) for key in next(iter(rows.values()))}
    print("mean over", len(rows), "clips:", {key: round(value, 3) for key, value in mean.items()})
    result = {"model": args.model, "data": args.data, "mask_data": args.mask_data, "frames": args.frames,
              "clips": len(rows), "mean": mean, "per_clip": rows}
    tmp = args.output.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(args.output)


if __name__ == "__main__":
    main()
