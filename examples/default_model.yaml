# The world model `h2r convert` uses by default (checkpoints/default): the `default` variant of
# benchmarks/experiment.py, i.e. `h2r train --config tiny --layout mesh_depth --steps 3000 --seed 0`.
# Pinned here so a rerun trains the same architecture whatever the `tiny` preset's defaults become.
preset: tiny
model:
  layout: mesh_depth
  frames: 17        # training clip length; longer videos are sampled in 17-frame windows
  height: 64
  width: 112
  patch_hw: 8
  dim: 128
  depth: 4
  heads: 4
train:
  steps: 3000
  batch_size: 4
  lr: 0.0005
  warmup_steps: 100
  ema_decay: 0.999
  cond_dropout: 0.1
  seed: 0
