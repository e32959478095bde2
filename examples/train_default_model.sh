#!/usr/bin/env bash
# Train the default world model that `h2r convert` uses (checkpoints/default): simulated panda_inspire
# table-top episodes -> nominal-trajectory training clips at 64x112, 17 frames -> tiny mesh_depth model.
#   examples/train_default_model.sh [WORK_DIR]
# The architecture and schedule are pinned in examples/default_model.yaml.
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:-data/default_model}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
h2r=".venv/bin/h2r"

"$h2r" simdata -o "$work/episodes" --episodes 48 --robot panda_inspire --seed 1 --size 64x112 --workers 2
"$h2r" prepare "$work/episodes" -o "$work/clips" --frames 17 --size 64x112 --signal nominal
"$h2r" train --data "$work/clips" --config examples/default_model.yaml --threads 1 -o "$work/run"
rm -rf checkpoints/default
mkdir -p checkpoints
cp -r "$work/run/checkpoint" checkpoints/default
rm -f checkpoints/default/train_state.safetensors checkpoints/default/train_state.json
echo "default model written to checkpoints/default"
