#!/usr/bin/env bash
# Train the default world model (checkpoints/default), from scratch, resumably, into WORK_DIR/run:
# simulated table-top episodes of four embodiments (panda_inspire, panda_allegro, panda_gripper,
# xarm7_inspire; ur5_inspire is kept out to test transfer) at 128x224 -> training clips of 17 frames
# rendered from the logged robot states (the render is exactly where the target's robot is, as on a
# converted human clip; docs/results.md measures it against nominal renders) whose static context is the
# scene without the robot (as hand removal gives it) -> the U-Net of examples/default_model.yaml (2000
# steps: about 2 h of training on this 2-core CPU; the shipped run took 124 min, partly beside other jobs).
#   examples/train_default_model.sh [WORK_DIR]      (then copies it to checkpoints/default)
# Rerun the same command after an interruption: finished data stages are skipped and training resumes
# from its last checkpoint (every 100 steps).
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:-data/default_model}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
h2r=".venv/bin/h2r"
robots="panda_inspire,panda_allegro,panda_gripper,xarm7_inspire"

# data stages are skipped when a rerun finds their finished output (their folders appear only when complete)
[ -f "$work/episodes/episodes.json" ] ||
  "$h2r" simdata -o "$work/episodes" --episodes 64 --robot "$robots" --size 128x224 --frames 96 --seed 11 --workers 2
[ -f "$work/clips_logged/summary.json" ] ||
  "$h2r" prepare "$work/episodes" -o "$work/clips_logged" --frames 17 --size 128x224 --signal logged --heldout 0.1 --static robot_free
steps=$(grep -E '^  steps:' examples/default_model.yaml | awk '{print $2}')
trained=$(.venv/bin/python -c "import json,sys; print(json.load(open(sys.argv[1]))['step'])" \
  "$work/run_logged/checkpoint/config.json" 2>/dev/null || echo 0)
if [ "$trained" -eq 0 ]; then
  "$h2r" train --data "$work/clips_logged" --config examples/default_model.yaml --threads 2 -o "$work/run_logged"
elif [ "$trained" -lt "$steps" ]; then
  "$h2r" train --data "$work/clips_logged" --config examples/default_model.yaml --threads 2 -o "$work/run_logged" --resume
fi
"$h2r" eval --model "$work/run_logged" --data "$work/clips_logged" --blur 0.5 1 2 -o "$work/eval.json"
rm -rf checkpoints/default.new
cp -r "$work/run_logged/checkpoint" checkpoints/default.new
rm -f checkpoints/default.new/train_state.safetensors checkpoints/default.new/train_state.json
[ -f checkpoints/default/MODEL_CARD.md ] && cp checkpoints/default/MODEL_CARD.md checkpoints/default.new/
rm -rf checkpoints/default && mv checkpoints/default.new checkpoints/default
echo "default model written to checkpoints/default (held-out scores: $work/eval.json; update its MODEL_CARD.md)"
