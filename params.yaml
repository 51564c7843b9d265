# One section per stage (each read into a typed dataclass: unknown keys fail).
# Paper-scale values: params-paper.yaml (each stage's doc in docs/ lists them beside these).

mini_data:
  seed: 0
  duration_scale: 1.0   # every clip's nominal length times this (tests use 0.5)
  amass: true
  grab: true
  table_height: 0.9     # m, GRAB table top
  random_reaches: 12    # extra reaching clips to random points (what the latent prior encodes)
  table_reaches: 12     # clips reaching down to just above a table top (the tabletop's pre-grasps)
  reach_table_height: 0.75  # m, that top: the tabletop's (synth_kitchens) and the counters' 0.72-0.76

retarget:
  seed: 0
  fps: 30.0
  min_length_s: 1.0
  max_floor_offset: 0.10
  max_joint_speed: 100.0
  max_root_speed: 12.0
  min_upright: 0.5
  smplx_model: ''

# Input data sets. The default is the generated mini dataset; for the real ones download AMASS
# and GRAB (README, "Real data") and set: amass: data/raw/amass, grab: data/raw/grab
data:
  amass: data/raw/mini/amass
  grab: data/raw/mini/grab

# PHC-X imitator. Mini scale: a few minutes on 2 cores. Paper scale: params-paper.yaml.
train_imitator:
  seed: 0
  num_envs: 32
  num_threads: 0
  nproc: 1                 # processes, torchrun data-parallel (docs/distributed.md)
  sim_backend: cpu          # cpu | warp (MuJoCo Warp, the [warp] extra: docs/gpu_backend.md)
  torch_threads: 1
  substeps: 4
  init_mean_pose: true
  env:
    max_episode_steps: 300
    termination_distance: 0.25
    action_scale: 0.2       # x half of each joint's range: sigma 0.05 = 0.031 rad (body joints)
    residual_actions: true  # PD targets = next reference pose + action (docs/imitation.md)
    device_resident: false  # true: task math in torch on the simulator's device (a GPU with
                            # sim_backend warp; docs/gpu_backend.md, "Device-resident tasks")
  model:
    actor_hidden:
    - 256
    - 256
    critic_hidden:
    - 256
    - 256
    activation: silu
  ppo:
    horizon: 32
    gamma: 0.99
    lam: 0.95
    clip: 0.2
    lr: 0.00001             # constant (desired_kl 0), as PHC
    desired_kl: 0.0
    epochs: 4
    minibatches: 2
    action_sigma: 0.05      # action units; rad: metrics/phc_x_details.json exploration_sigma_rad
    max_grad_norm: 300.0     # a guard against spikes (norms ~130 early), not a clip every step
    clip_value: false
  runner:
    iterations: 150         # 154k samples, about 3.5 minutes on 2 cores (CI's mini run)
    update_threads: 2       # torch threads for the update: 0.40 -> 0.24 s an iteration
    save_every: 10
    keep_checkpoints: 2
    seed: 0

# GRAB objects -> simulation assets, and pre-grasps (docs/objects.md). Paper scale: the same
# rules; the split lists are the paper's plus the mini set's two extra primitives.
extract_pregrasps:
  pregrasp_offset_s: 0.1    # pre-grasp = this long before the first contact frame
  hand_use_distance: 0.2    # m: a hand is used if a joint of it is this close at contact
  contact_distance: 0.015   # m: contact by distance where a sequence has no labels
  wrist_source: hand        # hand: GRAB's MANO hand translation; body: humanoid FK
  keep_unlisted: false      # sequences of objects in neither list are skipped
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
    preprocess: auto        # CoACD manifold preprocessing: off for watertight meshes
    preprocess_resolution: 50
    coacd_resolution: 2000
    mcts_iterations: 150
    coacd_seed: 0
    max_open_edges: 0.05
    min_hull_volume: 1.0e-8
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

# PULSE-X latent motion prior, distilled from PHC-X by online DAgger (docs/prior.md). Mini
# scale: about 5 minutes on 2 cores. Paper scale: params-paper.yaml.
distill_prior:
  seed: 0
  num_envs: 16
  num_threads: 0
  nproc: 1                 # processes, torchrun data-parallel (docs/distributed.md)
  sim_backend: cpu          # cpu | warp (MuJoCo Warp, the [warp] extra: docs/gpu_backend.md)
  device_resident: false    # true: DAgger (env math, teacher, student) on the sim's device
  torch_threads: 1          # tiny networks on a shared CPU: one intra-op thread is fastest
  init_mean_pose: true
  init_normalizer_from_teacher: true
  reset_pose_noise: 0.08    # rad, joint noise at each reset (the latent must carry the goal)
  reference_noise:          # smooth random arm offsets on the references (docs/prior.md);
    sd: 0.0                 # rad; 0.4 doubles the decoder's gain but costs 55 mm E_mpjpe
    hold: 20                # frames between keyframes
    termination_distance: 0.6
  model:
    latent_dim: 48
    encoder_hidden:
    - 512
    - 256
    decoder_hidden:
    - 512
    - 256
    prior_hidden:
    - 512
    - 256
    activation: silu
    residual_encoder: true
    encoder_log_sigma_init: 0.0   # -3 with reference_noise (docs/prior.md)
  dagger:
    iterations: 300           # 154k samples, about 5 minutes on 2 cores (docs/prior.md:
    horizon: 32               # 200 left success gaps of 0.125 and 0.031 over seeds, against
    epochs: 4                 # a target of 0.10; 300 without ema: 0.031, 0.031, 0.125;
    minibatches: 4            # with ema: 0.063, 0, 0.063)
    ema: 0.95                 # the exported student: the weights' moving average, per iteration
    update_threads: 2         # torch threads for the update alone (benchmarks/bench_distill.py)
    lr: 0.0005
    lr_final: 0.00005         # the lr linearly 5e-4 -> 5e-5 by the last iteration (constant, the
                              # student's success swung 0-0.22 between checkpoints)
    max_grad_norm: 1.0
    save_every: 10
    keep_checkpoints: 2
    seed: 0
  loss:
    kl_weight_start: 0.0001
    kl_weight_end: 0.001
    kl_anneal_iterations: 20
    smooth_weight: 0.005
    free_bits: 0.0            # nats per latent dim left unpenalised (0.25 with reference_noise)
  standing:
    num_steps: 150          # 5 s at 30 Hz
    fall_head_height: 0.9   # m (standing head: ~1.5 m)
    start_head_height: 1.3
    random_sigma: 0.3
  authority:                # closed loop: wrist spread and upright share (docs/prior.md)
    sigmas:                 # z_task scales: the task policy's sigma, a unit
    - 0.36
    - 1.0
    rollouts: 16            # copies per standing start
    starts: 4               # spread over the tabletop's standing frames (start_frames)
    start_frames: standing  # standing: the tabletop's starts | clips: clips' first frames (the
                            # earlier measure, docs/prior.md)
    num_threads: 2          # simulation threads (the figures do not depend on it)
    explore_steps: 30       # 1 s of latent noise, then the prior's mean to 5 s
    total_steps: 150
    fall_head_height: 0.9
    basis: 8                # and in the residual basis' 8 directions (the oracle's actions)
    held: true              # and with one z per rollout held for the second (a command)
    min_head_height: 1.3

synth_kitchens:
  layouts:
  - kitchen_single_wall
  - kitchen_galley
  - kitchen_l_shaped
  - kitchen_u_shaped
  - kitchen_peninsula
  - kitchen_island
  scenes_per_layout: 1      # paper: 80 (6 x 80 = 480 scenes)
  test_fraction: 0.17       # mini: 1 of 6 scenes held out
  seed: 0
  split_seed: 0
  max_attempts: 3
  workers: 2
  num_spawns: 20
  num_placements: 64
  humanoid_radius: 0.35     # m
  humanoid_height: 1.8      # m
  humanoid_arm_span: 0.9    # m, T-pose arms kept clear (yaw turned to fit)
  object_radius: 0.08       # m, footprint of the largest object
  object_height: 0.3        # m
  reach: 0.45               # m from the counter's front edge
  door_damping: 0.5
  door_friction: 0.05
  drawer_damping: 5.0
  drawer_friction: 0.5
  density: 500.0
  export_usd: true
  tabletop:
    table_size:
    - 0.8
    - 1.2
    - 0.75
    table_pos:
    - 0.7
    - 0.0
    placement_margin: 0.1
    spawn_distance:
    - 0.25
    - 0.45
    spawn_half_width: 0.3

# Planned demonstrations (docs/plan.md): receding-horizon sampling through the prior, the
# simulator as its model, on the training objects of train_oracle.env. Mini scale: 4 episodes,
# under 2 minutes on 2 cores.
plan_demos:
  seed: 0
  per_object: 1            # demonstrations per training object
  num_threads: 0
  substeps: 4
  planner:
    samples: 32            # rollouts per replan
    horizon: 16            # control steps looked ahead
    replan_every: 4
    knots: 4
    sigma: 0.8             # per knot, in the residual basis' units
    iterations: 1          # 1: predictive sampling; > 1: the cross-entropy method
    elites: 4
    action_clip: 3.0
    fail_penalty: 20.0

# Tabletop state oracle (Omnigrasp-style baseline, docs/tabletop.md): privileged object state,
# an MLP in the PULSE-X latent space. Mini scale: a few minutes on 2 cores.
train_oracle:
  seed: 0
  num_envs: 64             # 64 envs x 40 iterations: 0.517-0.553 of the untrained distance at
                           # seeds 0-2 through the mini prior, both hands (16 x 80 or
                           # x 120: 0.64-0.90 through an older prior; docs/prior.md)
  num_threads: 0
  nproc: 1                 # processes, torchrun data-parallel (docs/distributed.md)
  sim_backend: cpu          # cpu | warp (MuJoCo Warp, the [warp] extra: docs/gpu_backend.md)
  torch_threads: 1
  substeps: 4
  eval_rounds: 2
  eval_seed: 1
  init_mean_pose: true      # joint actions only: start at a standing pose
  env:
    split: train
    action_space: latent      # latent (PULSE-X) | joints (ablation)
    latent_basis: 8           # act in the prior's 8 main residual directions (docs/prior.md)
    device_resident: false    # true: the step's math in torch on the simulator's device
    contact_start_s: 2.0
    carry_s: 2.0
    release_s: 1.0
    goal_period_s: 2.0
    spawn_y: hand             # the commanded hand's shoulder in front of its pre-grasp (the
                              # region's spawn asked 39 % of the hands to reach across the body;
                              # docs/tabletop.md)
    rewards:
      approach: {weight: 5.0, params: {radius: 0.2}}
      pregrasp:  # pays from 0.5 m, 0.82 at 0.1 m (k 100: nothing beyond 0.2, 0.37 at 0.1)
        weight: 1.0
        params: {radius: 0.5, w_pos: 0.5, w_rot: 0.3, k_pos: 20.0, k_rot: 100.0}
      object: {weight: 1.0, params: {k: 5.0}}
      release: {weight: 1.0, params: {}}
      look_at: {weight: 0.1, params: {}}
  model:
    actor_hidden:
    - 256
    - 256
    critic_hidden:
    - 256
    - 256
    activation: silu
  ppo:
    grad_clip: separate       # the critic's norm (its loss grows with the returns) and the
                              # policy's clipped apart (docs/rl.md)
    horizon: 32
    gamma: 0.99
    lam: 0.95
    clip: 0.2
    lr: 0.00015             # constant (adapted per minibatch it sank to 1.5e-6);
                            # KL ~0.02, clip fraction ~0.2 in the basis
    desired_kl: 0.0
    epochs: 4
    minibatches: 4
    action_sigma: 1.0         # in the basis: a typical residual per direction (the paper's
                              # 0.36 is in raw latent units)
  runner:
    iterations: 40            # 82k samples: about 3 minutes on 2 cores
    save_every: 20
    keep_checkpoints: 2
    seed: 0
  demos:                    # learning from plan_demos' episodes (docs/plan.md); 0 and 0: pure PPO
    bc_epochs: 50             # behaviour-cloning passes before PPO
    aug_coef: 0.5             # weight of the demonstrations' NLL in every PPO minibatch,
    aug_decay: 0.95           # times this per iteration (docs/experiments/planner-grasps.md)

# Visual tabletop policy (docs/visual_policy.md): CNN(-Siamese)-GRU-MLP from the agent's view,
# recurrent PPO, asymmetric critic. Mini scale: about 9 minutes on 2 cores; paper: params-paper.yaml.
train_tabletop:
  seed: 0
  num_envs: 32
  num_threads: 0
  nproc: 1                 # processes, torchrun data-parallel (docs/distributed.md)
  sim_backend: cpu          # cpu | warp (MuJoCo Warp, the [warp] extra: docs/gpu_backend.md)
  render_backend: cpu       # cpu (OpenGL) | warp (ray caster)
  torch_threads: 2           # the update on both cores (1.6x the samples/s of one thread)
  substeps: 4
  eval_rounds: 1
  eval_seed: 1
  init_mean_pose: true
  log_frames: 4
  env:
    split: train
    action_space: latent      # latent (PULSE-X) | joints (ablation)
    latent_basis: 8           # the oracle's action space: the prior's 8 main residual directions
                              # (in raw latent units at sigma 0.36 the decoder barely answered)
    contact_start_s: 2.0
    carry_s: 2.0
    release_s: 1.0
    goal_period_s: 2.0
    spawn_y: hand             # as the oracle's (docs/tabletop.md)
    rewards:
      approach: {weight: 5.0, params: {radius: 0.2}}
      pregrasp:  # as the oracle's
        weight: 1.0
        params: {radius: 0.5, w_pos: 0.5, w_rot: 0.3, k_pos: 20.0, k_rot: 100.0}
      object: {weight: 1.0, params: {k: 5.0}}
      release: {weight: 1.0, params: {}}
      look_at: {weight: 0.1, params: {}}   # ablation: weight 0
  model:
    modality: stereo          # rgb (128 px) | rgbd (100 px) | stereo (2 x 80 px)
    image_size: 80            # ablation: resolution
    cnn_channels:
    - 32
    - 32
    - 32
    cnn_kernels:
    - 5
    - 3
    - 3
    cnn_features: 128
    gru_hidden: 128
    mlp_hidden:               # paper: [2048, 2048, 1024, 1024, 512, 512]
    - 256
    - 256
    critic_hidden:
    - 256
    - 256
    activation: silu
    recurrent: true
  ppo:
    grad_clip: separate       # as the oracle's (docs/rl.md)
    horizon: 32
    seq_len: 16
    gamma: 0.99
    lam: 0.95
    clip: 0.2
    lr: 0.0001              # at 3e-4 the clip fraction was 0.4-0.7
    desired_kl: 0.0
    epochs: 4
    minibatches: 4
    action_sigma: 1.0         # in the basis, as the oracle's (the paper's 0.36 is in raw latent
                              # units)
    action_sigma_final: 0.5   # annealed 1.0 -> 0.5 over the run (at a fixed 1.0 the deterministic
                              # policy stayed at 0.885 of untrained; docs/visual_policy.md)
  runner:
    iterations: 30            # 30,720 samples
    save_every: 10
    keep_checkpoints: 2
    seed: 0

# Kitchen tasks (docs/kitchen.md): search, transport, drawers in the training kitchens, warm-
# started from models/tabletop_<warm_start>/ (the network is that folder's). Mini: a few
# minutes on 2 cores, segments of 6 s instead of the paper's 10 s; paper: params-paper.yaml.
train_kitchen:
  seed: 0
  warm_start: stereo          # the tabletop policy: models/tabletop_<warm_start>/
  envs_per_scene: 2           # x 5 training kitchens
  nproc: 1                    # processes, torchrun data-parallel (docs/distributed.md)
  sim_backend: cpu            # cpu | warp (docs/gpu_backend.md)
  render_backend: cpu
  num_threads: 0
  torch_threads: 1
  substeps: 4
  eval_envs_per_scene: 2
  eval_rounds: 1
  eval_seed: 1
  log_frames: 4
  env:
    split: train
    action_space: latent
    latent_basis: 8           # the warm start's action space (train_tabletop's)
    contact_start_s: 3.0      # paper-scale default 5 + 4 + 1 = 10 s a segment (300 frames)
    carry_s: 2.0
    release_s: 1.0
    segments: 1               # new target every segment (paper scale: several)
    objects_per_env: 6        # the target and five distractors (the mini split has 4)
    drawer_fraction: 0.5
    rewards:
      approach: {weight: 5.0, params: {radius: 0.2}}
      pregrasp:
        weight: 1.0
        params: {radius: 0.2, w_pos: 0.5, w_rot: 0.3, k_pos: 100.0, k_rot: 100.0}
      object: {weight: 1.0, params: {k: 5.0}}
      drawer: {weight: 1.0, params: {}}
      release: {weight: 1.0, params: {}}
      look_at: {weight: 0.1, params: {}}
  ppo:
    horizon: 32
    seq_len: 16
    gamma: 0.99
    lam: 0.95
    clip: 0.2
    lr: 0.0001              # at 3e-4 the clip fraction was 0.4-0.7
    desired_kl: 0.0
    epochs: 4
    minibatches: 4
    action_sigma: 1.0         # in the basis, train_tabletop's starting std (it anneals to 0.5)
  runner:
    iterations: 6
    save_every: 2
    keep_checkpoints: 2
    seed: 0

# Evaluation of every trained policy (docs/evaluation.md): deterministic actions, fixed seeds,
# the paper's tables in reports/report.md, videos and MCAP logs. Mini: about 2 minutes.
evaluate:
  seed: 1
  tasks:                                         # registry names (pdc/eval/tasks.py)
  - imitation
  - prior
  - tabletop
  - kitchen
  splits:                     # object splits (kitchens: scenes too)
  - train
  - test
  num_threads: 0
  torch_threads: 1
  episodes: 16                # per split, state policies (paper scale: 1000s)
  visual_episodes: 4          # per split, policies that render their input
  imitation_envs: 16
  standing_envs: 8
  kitchen_envs_per_scene: 2  # x 5 training kitchens / 1 test kitchen
  video_episodes: 1           # recorded per policy: MP4 + MCAP
  video_max_steps: 200
  video_height: 160
  jpeg_quality: 80
