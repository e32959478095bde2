#!/usr/bin/env bash
# Train the default world model on with some two-arm data (issue #24), resumably, into WORK_DIR/run:
# 24 two-arm episodes (bimanual_panda_inspire and bimanual_panda_gripper, each arm its own task and object) at
# 128x224 -> 17-frame clips rendered from the logged states with a robot-free static context, as the default's ->
# mixed with the default's own one-arm clips (DEFAULT_WORK, from examples/train_default_model.sh) -> 600 steps of
# examples/default_model_bimanual.yaml from checkpoints/default.
#   examples/train_bimanual_model.sh [WORK_DIR] [DEFAULT_WORK]
# Rerun the same command after an interruption: finished data stages are skipped and training resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:-data/bimanual_model}"
default_work="${2:-data/default_model}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
h2r=".venv/bin/h2r"
[ -f "$default_work/clips_logged/summary.json" ] || {
  echo "no one-arm clips in $default_work/clips_logged: run examples/train_default_model.sh first" >&2; exit 2; }
[ -f "$work/episodes/episodes.json" ] ||
  "$h2r" simdata -o "$work/episodes" --episodes 24 --robot bimanual_panda_inspire,bimanual_panda_gripper \
    --size 128x224 --frames 96 --seed 21 --workers 2
[ -f "$work/clips_logged/summary.json" ] ||
  "$h2r" prepare "$work/episodes" -o "$work/clips_logged" --frames 17 --size 128x224 --signal logged --heldout 0.1 \
    --static robot_free
mkdir -p "$work/mixed"  # both clip sets in one folder, as links
for f in "$default_work"/clips_logged/*.npz "$work"/clips_logged/*.npz; do
  ln -sf "$(realpath "$f")" "$work/mixed/$(basename "$(dirname "$(dirname "$f")")")_$(basename "$f")"
done
steps=$(grep -E '^  steps:' examples/default_model_bimanual.yaml | awk '{print $2}')
trained=$(.venv/bin/python -c "import json,sys; print(json.load(open(sys.argv[1]))['step'])" \
  "$work/run/checkpoint/config.json" 2>/dev/null || echo 0)
if [ "$trained" -eq 0 ]; then
  "$h2r" train --data "$work/mixed" --config examples/default_model_bimanual.yaml --init checkpoints/default \
    --threads 2 -o "$work/run"
elif [ "$trained" -lt "$steps" ]; then
  "$h2r" train --data "$work/mixed" --config examples/default_model_bimanual.yaml --threads 2 -o "$work/run" --resume
fi
echo "model written to $work/run/checkpoint"
