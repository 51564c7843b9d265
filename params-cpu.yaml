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
  runner:                   # residual basis as the mini run (params.yaml: env.latent_basis)
    iterations: 2000        # 1.02M samples (50x the mini run): about 1 hour on 2 cores
    save_every: 200
    keep_checkpoints: 10
