# The long CPU runs (python -m pdc.tools.cpu_run STAGE): overrides of params.yaml, merged key by
# key; everything not named here is the mini params. Results: docs/results/<stage>_cpu.json and
# docs/img/<stage>_cpu_run.png (README, "Training the motion imitator").
train_imitator:
  runner:
    iterations: 2200        # 2.25M samples: about 1 hour on 2 cores
    save_every: 100
    keep_checkpoints: 30    # every one is evaluated for the curve
distill_prior:              # from models/phc_x_cpu (the imitator's long run)
  dagger:
    iterations: 240         # 123k samples: about 8 minutes on 2 cores (docs/prior.md)
    save_every: 20
    keep_checkpoints: 12
train_oracle:               # through models/pulse_x_cpu (the prior's long run), in its
  num_envs: 64              # residual basis as the mini run (params.yaml: env.latent_basis);
                            # 64 envs: 1.7x the samples/s of 16 on 2 cores, KL 0.01 at lr 1.5e-4
  env:
    rewards:                # approach pays progress down to 5 cm (the mini run's 0.2 m left a
      approach: {weight: 5.0, params: {radius: 0.05}}  # dead zone where pregrasp pays ~0.01)
  ppo:
    lr: 0.0003              # adapted per epoch toward KL 0.03, within [5e-5, 3e-4] (the 16-env
    desired_kl: 0.03        # run at a constant 1.5e-4 reached KL 0.06-0.15 after 1,000
    lr_min: 0.00005         # iterations)
    lr_max: 0.0003
  runner:
    iterations: 1500        # 3.07M samples (75x the mini run): ~1.1 h alone on 2 cores
    save_every: 150
    keep_checkpoints: 10
