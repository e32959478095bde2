#!/usr/bin/env bash
# Train the default world model that `h2r convert` uses (checkpoints/default): simulated panda_inspire
# table-top episodes -> nominal-trajectory training clips at 64x112, 17 frames -> tiny mesh_depth model.
# These are the data and training commands of the `default` variant of benchmarks/experiment.py
# (the `mesh_depth` command with 3000 steps).
#   examples/train_default_model.sh [WORK_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:-data/default_model}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
h2r=".venv/bin/h2r"

# data stages are skipped when a rerun finds their finished output (their folders appear only when complete)
[ -f "$work/episodes/episodes.json" ] ||
  "$h2r" simdata -o "$work/episodes" --episodes 48 --robot panda_inspire --size 64x112 --frames 96 --seed 1 --workers 2
[ -f "$work/clips/summary.json" ] ||
  "$h2r" prepare "$work/episodes" -o "$work/clips" --frames 17 --size 64x112 --signal nominal --heldout 0.1
"$h2r" train --data "$work/clips" --config examples/default_model.yaml --threads 1 -o "$work/run"
"$h2r" eval --model "$work/run" --data "$work/clips" -o "$work/eval.json"
rm -rf checkpoints/default
mkdir -p checkpoints
cp -r "$work/run/checkpoint" checkpoints/default
rm -f checkpoints/default/train_state.safetensors checkpoints/default/train_state.json
echo "default model written to checkpoints/default"
