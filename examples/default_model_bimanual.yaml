# The default model (examples/default_model.yaml, checkpoints/default) trained on for 600 more steps on a mix
# of its own one-arm clips and two-arm clips (h2r simdata with bimanual_panda_inspire and bimanual_panda_gripper:
# each arm its own task and object), for issue #24's "with some bimanual data" against the default's zero-shot.
# The command: examples/train_bimanual_model.sh. Same network; a lower peak learning rate, as a fine-tune.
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
  sample_steps: 4
  sample_noise_scale: 0.0
train:
  steps: 600
  batch_size: 4
  lr: 0.0003
  warmup_steps: 50
  ema_decay: 0.998
  cond_dropout: 0.1
  moving_weight: 4.0
  crop_hw: [64, 112]
  crop_focus: 0.5
  ckpt_every: 100
  eval_every: 300
  sample_every: 600
  seed: 2
