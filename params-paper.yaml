# Paper-scale parameters (PDC / PHC-X), beside the mini defaults in params.yaml.
# Use them with the real data sets:  cp params-paper.yaml params.yaml && make run
# or per key:  dvc exp run -S train_imitator.num_envs=3072 ...
# Values from the papers: lr 2e-5, action_sigma 0.05, gamma 0.99, clip 0.2 (PHC-X). The network
# sizes follow PHC+/PULSE; num_envs, epochs, minibatches and iterations are our estimates for
# ~10^9 samples (see docs/imitation.md). On CPU one env-step costs ~0.4 ms per core.
# The training stages run as 8 processes (nproc: 8, the paper's 8 GPUs); num_envs is per
# process, so the totals stay the paper's (docs/distributed.md).
mini_data:
  seed: 0
  duration_scale: 1.0
  amass: true
  grab: true
  table_height: 0.9
  random_reaches: 12
  table_reaches: 12
  reach_table_height: 0.75
retarget:
  seed: 0
  fps: 30.0
  min_length_s: 1.0
  max_floor_offset: 0.1
  max_joint_speed: 100.0
  max_root_speed: 12.0
  min_upright: 0.5
  smplx_model: ''
data:
  amass: data/raw/amass
  grab: data/raw/grab
train_imitator:
  seed: 0
  num_envs: 384     # per process: 8 x 384 = 3072 envs in all
  nproc: 8          # 8 GPUs / processes (torchrun; docs/distributed.md)
  num_threads: 0
  torch_threads: 0
  substeps: 4
  init_mean_pose: true
  env:
    max_episode_steps: 300
    termination_distance: 0.25
    action_scale: 1.0
  model:
    actor_hidden:
    - 2048
    - 1536
    - 1024
    - 1024
    - 512
    - 512
    critic_hidden:
    - 2048
    - 1536
    - 1024
    - 1024
    - 512
    - 512
    activation: silu
  ppo:
    horizon: 32
    gamma: 0.99
    lam: 0.95
    clip: 0.2
    lr: 2.0e-05
    desired_kl: 0.0
    epochs: 5
    minibatches: 4
    action_sigma: 0.05
  runner:
    iterations: 100000
    save_every: 250
    keep_checkpoints: 5
    seed: 0
distill_prior:
  seed: 0
  num_envs: 384     # per process: 8 x 384 = 3072 envs in all
  nproc: 8          # 8 GPUs / processes (torchrun; docs/distributed.md)
  num_threads: 0
  torch_threads: 0
  init_mean_pose: true
  init_normalizer_from_teacher: true
  model:
    latent_dim: 48
    encoder_hidden: [3072, 1024, 512]
    decoder_hidden: [3072, 1024, 512]
    prior_hidden: [3072, 1024, 512]
    activation: silu
    residual_encoder: true
  dagger: {iterations: 10000, horizon: 32, epochs: 5, minibatches: 4, lr: 0.0005, max_grad_norm: 1.0, save_every: 250, keep_checkpoints: 5, seed: 0}
  loss: {kl_weight_start: 0.001, kl_weight_end: 0.01, kl_anneal_iterations: 2000, smooth_weight: 0.005}
  standing: {num_steps: 150, fall_head_height: 0.9, start_head_height: 1.3, random_sigma: 0.3}
extract_pregrasps:
  pregrasp_offset_s: 0.1
  hand_use_distance: 0.2
  contact_distance: 0.015
  wrist_source: hand
  keep_unlisted: false
  train_objects:
  - torusmedium
  - flashlight
  - bowl
  - lightbulb
  - alarmclock
  - hammer
  - scissors
  - cylindermedium
  - stapler
  - phone
  - duck
  - airplane
  - knife
  - cup
  - wineglass
  - fryingpan
  - cylindersmall
  - waterbottle
  - banana
  - mouse
  - flute
  - headphones
  - stamp
  - toothbrush
  - watch
  - cubesmall
  test_objects:
  - apple
  - binoculars
  - camera
  - mug
  - toothpaste
  - spheremedium
  objects:
    workers: 2
    coacd_threshold: 0.05
    max_hulls: 16
    preprocess: auto
    preprocess_resolution: 50
    coacd_resolution: 2000
    mcts_iterations: 150
    coacd_seed: 0
    max_open_edges: 0.05
    min_hull_volume: 1.0e-08
    render_max_faces: 20000
    density: 1000.0
    friction:
    - 1.0
    - 0.005
    - 0.0001
    condim: 4
    bps_points: 512
    bps_radius: 0.2
    bps_seed: 0
synth_kitchens:
  layouts: [kitchen_single_wall, kitchen_galley, kitchen_l_shaped, kitchen_u_shaped,
    kitchen_peninsula, kitchen_island]
  scenes_per_layout: 80
  test_fraction: 0.1333
  seed: 0
  split_seed: 0
  max_attempts: 3
  workers: 2
  num_spawns: 20
  num_placements: 64
  humanoid_radius: 0.35
  humanoid_height: 1.8
  humanoid_arm_span: 0.9
  object_radius: 0.08
  object_height: 0.3
  reach: 0.45
  door_damping: 0.5
  door_friction: 0.05
  drawer_damping: 5.0
  drawer_friction: 0.5
  density: 500.0
  export_usd: true
  tabletop:
    table_size: [0.8, 1.2, 0.75]
    table_pos: [0.7, 0.0]
    placement_margin: 0.1
    spawn_distance: [0.25, 0.45]
    spawn_half_width: 0.3

# The tabletop state oracle at the paper's settings (PPO: sigma 0.36, gamma 0.99, clip 0.2,
# lr 2e-5; Omnigrasp-size MLP). Thousands of envs want a GPU backend (issue: scale out).
train_oracle:
  seed: 0
  num_envs: 128     # per process: 8 x 128 = 1024 envs in all
  nproc: 8          # 8 GPUs / processes (torchrun; docs/distributed.md)
  num_threads: 0
  torch_threads: 0
  substeps: 4
  eval_rounds: 4
  eval_seed: 1
  init_mean_pose: true
  env:
    split: train
    action_space: latent
    contact_start_s: 2.0
    carry_s: 2.0
    release_s: 1.0
    goal_period_s: 2.0
    rewards:
      approach: {weight: 5.0, params: {radius: 0.2}}
      pregrasp: {weight: 1.0, params: {radius: 0.2, w_pos: 0.5, w_rot: 0.3, k_pos: 100.0, k_rot: 100.0}}
      object: {weight: 1.0, params: {k: 5.0}}
      release: {weight: 1.0, params: {}}
      look_at: {weight: 0.1, params: {}}
  model: {actor_hidden: [2048, 1024, 512], critic_hidden: [2048, 1024, 512], activation: silu}
  ppo: {horizon: 32, gamma: 0.99, lam: 0.95, clip: 0.2, lr: 0.00002, desired_kl: 0.0, epochs: 5, minibatches: 4, action_sigma: 0.36}
  runner: {iterations: 100000, save_every: 500, keep_checkpoints: 5, seed: 0}
train_tabletop:
  seed: 0
  num_envs: 24      # per process: 8 x 24 = 192 envs in all
  nproc: 8          # 8 GPUs / processes (torchrun; docs/distributed.md)
  num_threads: 0
  torch_threads: 0
  substeps: 4
  eval_rounds: 4
  eval_seed: 1
  init_mean_pose: true
  log_frames: 8
  env:
    split: train
    action_space: latent
    contact_start_s: 2.0
    carry_s: 2.0
    release_s: 1.0
    goal_period_s: 2.0
    rewards:
      approach: {weight: 5.0, params: {radius: 0.2}}
      pregrasp: {weight: 1.0, params: {radius: 0.2, w_pos: 0.5, w_rot: 0.3, k_pos: 100.0, k_rot: 100.0}}
      object: {weight: 1.0, params: {k: 5.0}}
      release: {weight: 1.0, params: {}}
      look_at: {weight: 0.1, params: {}}
  model:
    modality: stereo
    image_size: 80
    cnn_channels: [32, 32, 32]
    cnn_kernels: [5, 3, 3]
    cnn_features: 128
    gru_hidden: 128
    mlp_hidden: [2048, 2048, 1024, 1024, 512, 512]
    critic_hidden: [2048, 1024, 512]
    activation: silu
    recurrent: true
  ppo: {horizon: 32, seq_len: 16, gamma: 0.99, lam: 0.95, clip: 0.2, lr: 0.00002, desired_kl: 0.0, epochs: 5, minibatches: 4, action_sigma: 0.36}
  runner: {iterations: 800000, save_every: 1000, keep_checkpoints: 5, seed: 0}

# Kitchen tasks at paper scale (docs/kitchen.md): 10 s segments (300 frames), three targets an
# episode, the training kitchens shared out over 8 processes (one simulator per kitchen).
train_kitchen:
  seed: 0
  warm_start: stereo
  envs_per_scene: 1       # 400 training kitchens / 8 ranks = 50 envs a rank
  nproc: 8
  num_threads: 0
  torch_threads: 0
  substeps: 4
  eval_envs_per_scene: 1
  eval_rounds: 4
  eval_seed: 1
  log_frames: 8
  env:
    split: train
    action_space: latent
    contact_start_s: 5.0
    carry_s: 4.0
    release_s: 1.0
    segments: 3
    objects_per_env: 6
    drawer_fraction: 0.5
    rewards:
      approach: {weight: 5.0, params: {radius: 0.2}}
      pregrasp: {weight: 1.0, params: {radius: 0.2, w_pos: 0.5, w_rot: 0.3, k_pos: 100.0, k_rot: 100.0}}
      object: {weight: 1.0, params: {k: 5.0}}
      drawer: {weight: 1.0, params: {}}
      release: {weight: 1.0, params: {}}
      look_at: {weight: 0.1, params: {}}
  ppo: {horizon: 32, seq_len: 16, gamma: 0.99, lam: 0.95, clip: 0.2, lr: 0.00002, desired_kl: 0.0, epochs: 5, minibatches: 4, action_sigma: 0.36}
  runner: {iterations: 400000, save_every: 1000, keep_checkpoints: 5, seed: 0}

# Evaluation at paper scale (docs/evaluation.md): more episodes per split, longer videos.
evaluate:
  seed: 1
  tasks: [imitation, prior, tabletop, kitchen]
  splits: [train, test]
  num_threads: 0
  torch_threads: 1
  episodes: 1024
  visual_episodes: 512
  imitation_envs: 1024
  standing_envs: 256
  kitchen_envs_per_scene: 4
  video_episodes: 4
  video_max_steps: 1200
  video_height: 360
  jpeg_quality: 85
