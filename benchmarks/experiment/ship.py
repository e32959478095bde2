"""Shipping the `default` variant as `checkpoints/default`, with a model card read from its run."""

from __future__ import annotations

import shutil
from pathlib import Path

from worldmodel.checkpoint import read_weights
from worldmodel.evaluate import BASELINES

from .design import BY_NAME, DEFAULT_MODEL, Scale
from .report import num, wall
from .run import Runner, checkpoint_meta, clip_summary, episode_index

BACKBONES = {"tiny": "Tiny pixel-space video DiT", "unet": "Convolutional video U-Net (`worldmodel/unet.py`)"}


def ship_default(work: Path, run: dict, seed: int, runner: Runner, scale: Scale, target: Path = DEFAULT_MODEL
                 ) -> Path:
    """Copy the `default` variant's checkpoint of ``seed`` to ``target`` (checkpoints/default) with a model card."""
    name = BY_NAME["default"].run_name(seed, scale)
    source = work / "runs" / name / "checkpoint"
    card = model_card(work, run, seed, runner, scale, name)
    if target.exists():
        shutil.rmtree(target)
    target.mkdir(parents=True)
    for file in ("config.json", "model.safetensors"):
        shutil.copy2(source / file, target / file)
    (target / "MODEL_CARD.md").write_text(card)
    return target


def model_card(work: Path, run: dict, seed: int, runner: Runner, scale: Scale, name: str) -> str:
    """The card of run ``name``, read from the run: its checkpoint (model, steps, training), its data (episode
    index, clip summary) and its evaluations; ``scale`` gives only the other variants' step budget."""
    source = work / "runs" / name / "checkpoint"
    meta = checkpoint_meta(source.parent)
    evaluation = run["results"]["default"][seed]
    means = {m: evaluation["methods"][m]["mean"] for m in ("model", *BASELINES)}
    rows = [f"| {m} | " + " | ".join(num(means[m].get(k)) for k in ("psnr", "ssim", "psnr_moving")) + " |"
            for m in means]
    commands = [c for c in runner.commands if any(k in c for k in ("h2r simdata", "--signal nominal", f"runs/{name}"))]
    extra = run.get("test_results", {}).get("default", {}).get(seed)
    test_index = episode_index(work, "test_")
    extra_line = [] if extra is None or test_index is None else [
        f"On {len(test_index['episodes'])} more held-out episodes (simdata seed {test_index['seed']}; "
        f"{extra['clips']} clips, {extra['clips_with_motion']} with motion), moving-object PSNR dB: "
        + ", ".join(f"{m} {num(extra['methods'][m]['mean'].get('psnr_moving'))}" for m in ("model", *BASELINES))
        + ".", ""]
    params = sum(t.numel() for t in read_weights(source / "model.safetensors").values())
    return "\n".join([
        "# Default world model (`h2r convert` without `--model`)", "",
        (f"{BACKBONES.get(meta['model']['backbone'], meta['model']['backbone'])}, layout `{meta['layout']}`, "
         f"{params / 1e6:.2f} M parameters, {meta['model']['frames']} frames at "
         f"{meta['model']['height']}x{meta['model']['width']}; longer videos are sampled in windows of that length. "
         "Trained from scratch on CPU by `python -m benchmarks.experiment` (its `default` variant: the `mesh_depth` "
         f"command for {meta['step']} steps, where the other variants train {scale.steps}); "
         "`examples/train_default_model.sh` runs the same data and training commands."), "",
        data_line(work),
        (f"- **Training:** {meta['step']} steps of batch {meta['train']['batch_size']}, AdamW lr "
         f"{meta['train']['lr']}, EMA {meta['train']['ema_decay']}, seed {meta['train']['seed']}; "
         "on a 2-core CPU (machine and load: `docs/results.md`; torch threads as in the command below), training "
         f"wall time {wall(run['train_s'].get(name), 'min')}."),
        (f"- **Held-out metrics** ({evaluation['clips']} clips, {evaluation['clips_with_motion']} with moving-object "
         f"pixels; sampling with {meta['model'].get('sample_steps', 20)} Euler steps, seed 0):"), "",
        "| method | PSNR dB | SSIM | moving-object PSNR dB |", "|---|---|---|---|", *rows, "", *extra_line,
        "Full comparison with the other variants: `docs/results.md`.", "", "## Commands", "", "```",
        *commands, "```", ""])


def data_line(work: Path) -> str:
    """The card's line on the training data: the robots, episodes and clips the run's data folders hold."""
    index, clips = episode_index(work), clip_summary(work, "clips_nominal")
    robots = ", ".join(f"`{robot}`" for robot in index["robots"])
    episodes = len(index["episodes"])
    heldout = len({c["episode"] for c in clips["clips"] if c["split"] == "heldout"})
    config = index["config"]
    return (f"- **Data:** {episodes} simulated table-top episodes of {robots} (`h2r simdata`, seed {index['seed']}) "
            f"of {config['n_frames']} frames at {config['height']}x{config['width']}, cut into {clips['frames']}-frame "
            f"clips at {clips['size'][0]}x{clips['size'][1]} rendered from the nominal trajectory "
            f"(`h2r prepare --signal nominal`); {heldout} of {episodes} episodes held out.")
