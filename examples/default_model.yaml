# The world model `h2r convert` uses by default (checkpoints/default; examples/train_default_model.sh): a video
# U-Net (worldmodel.unet) that warps the static frame, places the rendered robot, relights it (one colour
# transform per clip, then per pixel) and paints the rest, trained on 64x112 crops centred on the robot or
# moving objects (clips with a robot-free static context) and sampled on whole 128x224 frames in 4 Euler
# steps from the noise's mean. Pinned here so a rerun trains the same
# thing whatever the `unet` preset becomes.
preset: unet
model:
  layout: mesh_depth
  frames: 9         # training window; longer videos are sampled in windows of this length
  height: 128
  width: 224
  channels: [32, 64, 128]
  blocks_per_level: 1
  max_flow_px: 24.0
  global_light: true
  sample_steps: 4
  sample_noise_scale: 0.0  # from the noise's mean: samples speckle the robot, and carried scenes gather it
train:
  steps: 2000
  batch_size: 4
  lr: 0.001
  warmup_steps: 100
  ema_decay: 0.999
  cond_dropout: 0.1
  moving_weight: 4.0
  crop_hw: [64, 112]
  crop_focus: 0.5
  carry_share: 0.5  # half the samples get their clip's decided carry as static context, as convert gives it
  ckpt_every: 100
  eval_every: 500
  sample_every: 1000
  seed: 0
