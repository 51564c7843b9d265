# The long CPU runs (python -m pdc.tools.cpu_run STAGE): overrides of params.yaml, merged key by
# key; everything not named here is the mini params. Results: docs/results/<stage>_cpu.json and
# docs/img/<stage>_cpu_run.png (docs/long_runs.md; every study: docs/experiments/).
train_imitator:
  runner:
    iterations: 2800        # 2.87M samples: about 1.3 hours on 2 cores (the committed run:
    save_every: 100         # 2,200 on the 20 clips without table reaches, then 600 more on
    keep_checkpoints: 30    # the 32); every checkpoint is evaluated for the curve
distill_prior:              # from models/phc_x_cpu (the imitator's long run)
  dagger:
    iterations: 600         # 307k samples: about 13 minutes on 2 cores (docs/experiments/; 240
    save_every: 50          # left the student 0.28 below its teacher on the 32 clips, failing
    keep_checkpoints: 12    # half the table reaches)
  authority:                # 8 of the tabletop's standing starts x 32 copies: 2 x 8 gave
    starts: 8               # 85-99 mm held, 16 x 16 at another seed agrees with 8 x 32 within
    rollouts: 32            # 15 mm (docs/experiments/authority-from-tabletop-starts.md)
train_oracle:               # through models/pulse_x_cpu (the prior's long run), in its
  num_envs: 64              # residual basis as the mini run (params.yaml: env.latent_basis);
                            # 64 envs: 1.7x the samples/s of 16 on 2 cores, KL 0.01 at lr 1.5e-4
  env:                      # (spawn_y: hand, the pregrasp term from 0.5 m and grad_clip:
    latent_basis: 16        # separate are the mini run's, params.yaml); the prior's 16 main
                            # residual directions (8: 0.245 m median at iteration 100, 16: 0.216;
                            # docs/experiments/basis-16-directions.md)
                            # (fresh starts throughout: a start curriculum, env.start_pool 4 ->
                            # 1,024 kept starts by halfway, ended at 0.135 m against 0.127;
                            # docs/experiments/start-curriculum.md)
    rewards:                # approach pays progress
      approach: {weight: 5.0, params: {radius: 0.05}}  # down to 5 cm (the mini run's 0.2 m
                                                       # left a dead zone where pregrasp paid
                                                       # ~0.01 at k_pos 100)
      hold: {weight: 1.0, params: {radius: 0.2, k_pos: 100.0, k_vel: 10.0}}  # a hand stopped
                                                       # at its pre-grasp (docs/tabletop.md)
      wrist: {weight: 1.0, params: {radius: 0.5, w_pos: 0.5, w_rot: 0.5, k_pos: 100.0,
                                    k_rot: 2.0}}       # the wrist alone: the last run stopped
                                                       # with it 13 cm and 0.7-1.4 rad off
                                                       # (docs/experiments/wrist-and-grasp-terms.md)
  ppo:
    lr: 0.0003              # adapted per epoch toward KL 0.02, within [1e-5, 3e-4] (KL 0.03:
    desired_kl: 0.02        # 0.034-0.044 and clip 0.31-0.35, and the median rose after 300;
    lr_min: 0.00001         # a 5e-5 floor held the lr in 48 % of the iterations from ~800 while
    lr_max: 0.0003          # KL rose to 0.04. This floor holds it in 73 %, KL 0.03 -> 0.05; a
                            # 1e-6 floor kept KL at 0.03 and clip at 0.28 over 1,500 iterations
                            # and ended at 0.146 m: docs/experiments/, the annealed std, the
                            # averaged prior's long runs and the lr floor)
    action_sigma_final: 0.4 # the exploration std 1.0 -> 0.4 by the last iteration (docs/rl.md;
                            # fixed at 1.0 the 600-iteration run ended at 0.189 m, 0.151 at 300)
    noise_correlation: 0.9  # AR(1) exploration noise, about 10 steps (docs/rl.md): from one
                            # fixed start, 200 iterations bring the hand to 0.047 m at contact
                            # start (white noise: 0.108; open-loop search: 0.037;
                            # docs/experiments/correlated-exploration.md)
  runner:
    iterations: 1200        # 2.46M samples (30x the mini run): ~65 min alone on 2 cores, ~72
    save_every: 100         # with the evaluation of its 12 checkpoints
    keep_checkpoints: 20    # (docs/experiments/long-runs-ema-prior.md)
train_tabletop:             # the visual policy (stereo 80x80), through models/pulse_x_cpu in its
  num_envs: 32              # residual basis, as the oracle's long run (params.yaml: the task and
  eval_rounds: 2            # action space are the oracle's); 64 evaluation episodes
  torch_threads: 2          # the update on both cores: 79 samples/s against 50 with 1 thread
  ppo:
    lr: 0.0001              # adapted per epoch toward KL 0.02, within [2e-5, 3e-4]
    desired_kl: 0.02
    lr_min: 0.00002
    lr_max: 0.0003
  runner:
    iterations: 320         # 328k samples: about 1.2 hours on 2 cores
    save_every: 40
    keep_checkpoints: 20
