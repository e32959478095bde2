# The world model `h2r convert` uses by default (checkpoints/default), trained by
# examples/train_default_model.sh. Pinned here so a rerun trains the same architecture
# whatever the `tiny` preset's defaults become.
preset: tiny
model:
  layout: mesh_depth
  frames: 17        # training clip length; sincos positions let it sample longer clips
  height: 64
  width: 112
  patch_hw: 8
  dim: 192
  depth: 6
  heads: 6
train:
  steps: 500
  batch_size: 4
  lr: 0.0005
  warmup_steps: 100
  ema_decay: 0.999
  cond_dropout: 0.1
  ckpt_every: 50
  seed: 0
