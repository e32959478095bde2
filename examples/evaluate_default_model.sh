#!/usr/bin/env bash
# Measure a world model against issue #21's criteria, sampled as `h2r convert` samples it, into WORK_DIR:
# held-out robot episodes of the four trained embodiments (simdata seed 12) and of `ur5_inspire` (seed 13, never
# trained on), the 40 held-out simulated human clips (humansim seeds 9101, 9102) with `panda_inspire`, the demo
# clip, few-step against 50-step sampling (the first FEWSTEP_CLIPS human clips of seed 9101) and, with STATE_STEPS
# > 0, a `state`-layout model trained on 16 episodes (seed 11) as the paper's Table 1 baseline; then
# benchmarks/world_model_checklist.py prints every margin with its interval and whether it holds.
#   examples/evaluate_default_model.sh [MODEL] [WORK_DIR]     (defaults: checkpoints/default, data/evaluate)
#   FEWSTEP_CLIPS=0 STATE_STEPS=0 examples/evaluate_default_model.sh    (skip the two slowest stages)
# Rerun after an interruption: finished stages are skipped (their outputs appear only when complete), so delete
# WORK_DIR's results (*.json) to measure another model on the same data.
set -euo pipefail
cd "$(dirname "$0")/.."
model="${1:-checkpoints/default}"
work="${2:-data/evaluate}"
fewstep_clips="${FEWSTEP_CLIPS:-10}"
state_steps="${STATE_STEPS:-400}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
h2r=".venv/bin/h2r"
robots="panda_inspire,panda_allegro,panda_gripper,xarm7_inspire"
clip_args=(--frames 17 --size 128x224 --heldout 1 --static robot_free)
mkdir -p "$work"

# data
[ -f "$work/test_episodes/episodes.json" ] ||
  "$h2r" simdata -o "$work/test_episodes" --episodes 16 --robot "$robots" --size 128x224 --frames 96 --seed 12 --workers 2
[ -f "$work/ur5_episodes/episodes.json" ] ||
  "$h2r" simdata -o "$work/ur5_episodes" --episodes 8 --robot ur5_inspire --size 128x224 --frames 96 --seed 13 --workers 2
for set in test ur5; do
  [ -f "$work/${set}_clips/summary.json" ] ||
    "$h2r" prepare "$work/${set}_episodes" -o "$work/${set}_clips" --signal nominal "${clip_args[@]}"
  [ -f "$work/${set}_clips_logged/summary.json" ] ||
    "$h2r" prepare "$work/${set}_episodes" -o "$work/${set}_clips_logged" --signal logged "${clip_args[@]}" --no-carry
done
for seed in 9101 9102; do
  [ -d "$work/heldout_s$seed" ] ||
    "$h2r" humansim -o "$work/heldout_s$seed" --clips 20 --seed "$seed" --size 128x224 --frames 81 --workers 2
done
mkdir -p "$work/demo_clip" && cp examples/hand_clip.npz "$work/demo_clip/"

# the model, as convert samples it
for set in test ur5; do
  [ -f "$work/$set.json" ] || "$h2r" eval --model "$model" --data "$work/${set}_clips" \
    --mask-data "$work/${set}_clips_logged" --blur 0.5 1 2 --strip "$work/$set.png" -o "$work/$set.json"
done
[ -f "$work/human.json" ] || "$h2r" score "$work/heldout_s9101" "$work/heldout_s9102" --robot panda_inspire \
  --model "$model" --strip "$work/human.png" --workers 2 -o "$work/human.json"
[ -f "$work/demo.json" ] || "$h2r" score "$work/demo_clip" --robot panda_inspire --model "$model" \
  --strip "$work/demo.png" -o "$work/demo.json"
checks=(--human-score "$work/human.json" --robot-eval "$work/test.json" --ur5-eval "$work/ur5.json"
        --demo-score "$work/demo.json")

if [ "$fewstep_clips" -gt 0 ]; then
  [ -f "$work/human_50steps.json" ] || "$h2r" score "$work/heldout_s9101" --robot panda_inspire --model "$model" \
    --steps 50 --limit "$fewstep_clips" --workers 2 -o "$work/human_50steps.json"
  checks+=(--fewstep-score "$work/human.json" "$work/human_50steps.json")
fi
if [ "$state_steps" -gt 0 ]; then
  [ -f "$work/state_episodes/episodes.json" ] ||
    "$h2r" simdata -o "$work/state_episodes" --episodes 16 --robot "$robots" --size 128x224 --frames 96 --seed 11 --workers 2
  [ -f "$work/state_clips/summary.json" ] || "$h2r" prepare "$work/state_episodes" -o "$work/state_clips" \
    --frames 17 --size 128x224 --signal nominal --heldout 0 --static robot_free --no-carry
  trained=$(.venv/bin/python -c "import json,sys; print(json.load(open(sys.argv[1]))['step'])" \
    "$work/run_state/checkpoint/config.json" 2>/dev/null || echo 0)
  [ "$trained" -ge "$state_steps" ] || "$h2r" train --data "$work/state_clips" --config examples/default_model.yaml \
    --layout state --steps "$state_steps" --seed 0 --threads 2 -o "$work/run_state" $([ "$trained" -eq 0 ] || echo --resume)
  [ -f "$work/test_state.json" ] || "$h2r" eval --model "$work/run_state" --data "$work/test_clips" \
    --mask-data "$work/test_clips_logged" -o "$work/test_state.json"
  checks+=(--state-eval "$work/test_state.json")
fi
.venv/bin/python benchmarks/world_model_checklist.py "${checks[@]}" -o "$work/checklist.json"
