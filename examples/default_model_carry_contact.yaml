# Attempt 8 of docs/world_model_v2.md: attempt 6 (examples/default_model_carry.yaml), whose carry gate also sees
# which pixels the rendered end effector touched at the window's start (`carry_contact`: at its depth, within
# 3 px), carried with it:
#   h2r train --data data/default_model/clips_logged --config examples/default_model_carry_contact.yaml \
#     --init checkpoints/default --threads 2 -o data/default_model/run_carry_contact
preset: unet
model:
  layout: mesh_depth
  frames: 9
  height: 128
  width: 224
  channels: [32, 64, 128]
  blocks_per_level: 1
  max_flow_px: 24.0
  global_light: true
  carry_eef: true
  carry_contact: true
  sample_steps: 4
  sample_noise_scale: 0.0
train:
  steps: 1000
  batch_size: 4
  lr: 0.001
  warmup_steps: 100
  ema_decay: 0.998
  cond_dropout: 0.1
  moving_weight: 4.0
  crop_hw: [64, 112]
  crop_focus: 0.75
  carry_gate_weight: 0.05
  ckpt_every: 100
  eval_every: 500
  sample_every: 1500
  seed: 1
