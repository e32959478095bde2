"""Running the experiment: its `h2r` commands (skipped when their output exists), the evaluations they leave,
the model-free controls and the retraining checks."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

from h2r.io import save_json
from h2r.prepare import SUMMARY_FILE
from h2r.sim.dataset import INDEX_FILE
from worldmodel.checkpoint import read_weights
from worldmodel.evaluate import evaluate

from .design import BLUR_PX, QUICK_CONFIG, REPO, SIGNALS, TEST_VARIANTS, VARIANTS, Scale, Variant


class Runner:
    """Runs `h2r` commands, skipping those whose output exists, and records them for the report."""

    def __init__(self, threads: int | None, dry: bool = False):
        self.commands: list[str] = []
        self.threads = threads
        self.dry = dry  # record commands whose output is missing, without running them

    def h2r(self, args: list[str], output: Path | bool, extra: tuple[str, ...] = ()) -> None:
        """Run ``h2r args + extra`` unless ``output`` (a path, or whether it is done) exists; records ``args``."""
        command = ("h2r " + shlex.join(args)).replace(f"{REPO}/", "")  # paths relative to the repository
        if command not in self.commands:
            self.commands.append(command)
        if output is True or (isinstance(output, Path) and output.exists()):
            print(f"done, skipped: {command}", flush=True)
            return
        if self.dry:
            print(f"not run (--report-only): {command}", flush=True)
            return
        print(command, flush=True)
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        if self.threads:
            env["OMP_NUM_THREADS"] = str(self.threads)
        subprocess.run([sys.executable, "-m", "h2r", *args, *extra], check=True, env=env, cwd=REPO)


def run_experiment(work: Path, scale: Scale, seeds: list[int], runner: Runner,
                   only: tuple[str, ...] = (), verify: tuple[str, ...] = ()) -> dict:
    """All stages; returns {variant: {seed: eval results}}, the same for the extra held-out episodes
    (``test_results``, TEST_VARIANTS only), training wall times, and the retraining checks (``reproduced``)
    of the ``verify`` variants and of any earlier ones found in ``work/verify``."""
    config = scale.config
    if config == "quick":
        config = str(work / "quick_config.json")
        work.mkdir(parents=True, exist_ok=True)
        Path(config).write_text(json.dumps(QUICK_CONFIG, indent=2) + "\n")
    train_seed, test_seed = scale.data_seeds
    datasets = (("", scale.episodes, train_seed, scale.heldout, SIGNALS),  # (prefix, episodes, seed, held-out, signals)
                ("test_", scale.test_episodes, test_seed, 1, ("nominal", "logged")))
    for prefix, n_episodes, seed, heldout, signals in datasets:
        episodes = work / f"{prefix}episodes"
        runner.h2r(["simdata", "-o", str(episodes), "--episodes", str(n_episodes), "--robot", scale.robot,
                    "--size", scale.size, "--frames", str(scale.episode_frames), "--seed", str(seed), "--workers",
                    str(scale.workers)], episodes / INDEX_FILE)  # the index is written last
        for signal in signals:
            clips = work / f"{prefix}clips_{signal}"
            runner.h2r(["prepare", str(episodes), "-o", str(clips), "--frames", str(scale.clip_frames),
                        "--size", scale.size, "--signal", signal, "--heldout", str(heldout), "--static", scale.static],
                       clips / SUMMARY_FILE)
    train_s: dict[str, float | None] = {}  # per finished run, from its checkpoint
    results: dict[str, dict[int, dict]] = {}
    test_results: dict[str, dict[int, dict]] = {}
    reproduced: dict[str, dict] = {}
    for v in VARIANTS:
        results[v.name] = {}
        if (only and v.name not in only) or v.name in scale.skipped:
            continue
        for seed in seeds:
            run = work / "runs" / v.run_name(seed, scale)
            steps = v.total_steps(scale)
            _train(runner, v, work, config, seed, steps, run)
            meta = checkpoint_meta(run)
            trained = meta.get("step") == steps
            if trained:  # the run's own training time, over all its resumed segments
                train_s[run.name] = meta.get("train_s")
            again = work / "verify" / run.name
            if run.name not in reproduced and (v.name in verify or _trained(again, steps)):
                _train(runner, v, work, config, seed, steps, again)
                if trained and _trained(again, steps):
                    reproduced[run.name] = _compare_weights(run, again)
            out = work / "eval" / f"{v.name}_s{seed}.json"
            options = ["--strip", str(out.with_suffix(".png")), *v.eval_options()]
            if (evaluation := _evaluate(runner, run, work, f"clips_{v.test_signal}", "clips_logged", seed, out,
                                        options)) is not None:
                results[v.name][seed] = evaluation
            if v.name in TEST_VARIANTS and (evaluation := _evaluate(
                    runner, run, work, "test_clips_nominal", "test_clips_logged", seed,
                    work / "eval_test" / f"{v.name}_s{seed}.json", v.eval_options())) is not None:
                test_results.setdefault(v.name, {})[seed] = evaluation
    frames = next((r["frames"] for seeds in results.values() for r in seeds.values()), None)  # the models' own
    controls = {} if only else {prefix: controls_of(work, prefix, frames) for prefix in ("", "test_")}
    return {"results": results, "test_results": test_results, "train_s": train_s, "reproduced": reproduced,
            "controls": controls, "data_provenance": data_provenance(work)}


def data_provenance(work: Path) -> dict:
    """What made the episodes of each data set in ``work`` (``provenance`` of its index; None when it predates it),
    keyed by the set's prefix ("" or "test_")."""
    indexes = {prefix: episode_index(work, prefix) for prefix in ("", "test_")}
    return {prefix: index.get("provenance") for prefix, index in indexes.items() if index is not None}


def episode_index(work: Path, prefix: str = "") -> dict | None:
    """The index `h2r simdata` wrote for ``work/{prefix}episodes`` (robots, seed, config, episodes); None if absent."""
    index = work / f"{prefix}episodes" / INDEX_FILE
    return json.loads(index.read_text()) if index.is_file() else None


def clip_summary(work: Path, name: str) -> dict:
    """The summary `h2r prepare` wrote for ``work/name`` (frames, size, clips with their episode and split)."""
    return json.loads((work / name / SUMMARY_FILE).read_text())


def controls_of(work: Path, prefix: str, frames: int | None) -> dict:
    """The baselines and blurred-static controls on the held-out clips of ``work/{prefix}clips_nominal``, over
    their first ``frames`` frames (the models' own; None: all), computed once and kept in ``work/controls`` (they
    need no model and are deterministic)."""
    out = work / "controls" / f"{prefix}blur_{'_'.join(f'{sigma:g}' for sigma in BLUR_PX)}_{frames or 'all'}f.json"
    if not out.is_file():
        save_json(out, evaluate(work / f"{prefix}clips_nominal", "heldout", mask_dir=work / f"{prefix}clips_logged",
                                blur_px=BLUR_PX, frames=frames))
    return json.loads(out.read_text())


def _train(runner: Runner, v: Variant, work: Path, config: str, seed: int, steps: int, run: Path) -> None:
    """`h2r train` of variant ``v`` into ``run``, resumed when a killed run left its state."""
    options = (["--threads", str(runner.threads)] if runner.threads else []) + v.train_options()
    runner.h2r(["train", "--data", str(work / f"clips_{v.train_signal}"), "--config", config, "--layout", v.layout,
                "--steps", str(steps), "--seed", str(seed), *options, "-o", str(run)], _trained(run, steps),
               ("--resume",) if (run / "checkpoint" / "train_state.safetensors").is_file() else ())


def _compare_weights(run: Path, again: Path) -> dict:
    """How far the weights of a retrained run are from the original's (None: different tensors)."""
    a, b = (read_weights(r / "checkpoint" / "model.safetensors") for r in (run, again))
    diff = max(float((a[k].double() - b[k].double()).abs().max()) for k in a) if a.keys() == b.keys() else None
    return {"identical": diff == 0.0, "max_abs_weight_diff": diff,
            "code_versions": [checkpoint_meta(r).get("code_version", "") for r in (run, again)]}


def _evaluate(runner: Runner, run: Path, work: Path, clips: str, mask_clips: str, seed: int, out: Path,
              extra: tuple[str, ...] | list[str] = ()) -> dict | None:
    """`h2r eval` of ``run`` on the held-out clips of ``work/clips`` (robot mask from ``work/mask_clips``)
    into ``out``; its results, or None when it has not run (--report-only)."""
    runner.h2r(["eval", "--model", str(run), "--data", str(work / clips), "--mask-data", str(work / mask_clips),
                "--seed", str(seed), *extra, "-o", str(out)], out)
    return json.loads(out.read_text()) if out.is_file() else None


def checkpoint_meta(run: Path) -> dict:
    """The run's checkpoint ``config.json`` (step, train_s, ...), empty when it has none."""
    config = run / "checkpoint" / "config.json"
    return json.loads(config.read_text()) if config.is_file() else {}


def _trained(run: Path, steps: int) -> bool:
    """Whether ``run`` holds a checkpoint of its last step (a killed run is resumed, not evaluated)."""
    return checkpoint_meta(run).get("step") == steps


