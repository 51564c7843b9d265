# One section per stage (each read into a typed dataclass: unknown keys fail).
# Paper-scale values: params-paper.yaml and docs/params.md.

mini_data:
  seed: 0
  duration_scale: 1.0   # every clip's nominal length times this (tests use 0.5)
  amass: true
  grab: true
  table_height: 0.9     # m, GRAB table top

retarget:
  seed: 0
  fps: 30.0
  min_length_s: 1.0
  max_floor_offset: 0.10
  max_joint_speed: 100.0
  max_root_speed: 12.0
  min_upright: 0.5
  smplx_model: ""

# Input data sets. The default is the generated mini dataset; for the real ones download AMASS
# and GRAB (README, "Real data") and set: amass: data/raw/amass, grab: data/raw/grab
data:
  amass: data/raw/mini/amass
  grab: data/raw/mini/grab

# PHC-X imitator. Mini scale: a few minutes on 2 cores. Paper scale: params-paper.yaml.
train_imitator:
  seed: 0
  num_envs: 16
  num_threads: 0
  substeps: 4
  init_mean_pose: true
  env:
    max_episode_steps: 300
    termination_distance: 0.25
    action_scale: 1.0
  model:
    actor_hidden: [256, 256]
    critic_hidden: [256, 256]
    activation: silu
  ppo:
    horizon: 32
    gamma: 0.99
    lam: 0.95
    clip: 0.2
    lr: 0.0001
    desired_kl: 0.01
    epochs: 4
    minibatches: 4
    action_sigma: 0.05
  runner:
    iterations: 60
    save_every: 10
    keep_checkpoints: 2
    seed: 0
