# The PDC-MuJoCo pipeline. Paths live here (and the input data set in params.yaml `data`);
# every stage script's flag defaults repeat them so each also runs by hand.
stages:
  mini_data:
    cmd: python stages/mini_data.py --out data/raw/mini
    deps:
      - stages/mini_data.py
      - pdc/__init__.py
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/grab_ids.py
      - pdc/data/mini
      - pdc/data/npz.py
      - pdc/data/rotations.py
      - pdc/humanoid/__init__.py
      - pdc/humanoid/builder.py
      - pdc/humanoid/kinematics.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
    params:
      - mini_data
    outs:
      - data/raw/mini/amass
      - data/raw/mini/grab

  retarget:
    cmd: >-
      python stages/retarget.py --amass ${data.amass} --hands ${data.grab}
      --out data/processed/motions --metrics metrics/retarget.json --no-progress
    deps:
      - stages/retarget.py
      - pdc/__init__.py
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/amass.py
      - pdc/data/build_library.py
      - pdc/data/grab.py
      - pdc/data/motionlib.py
      - pdc/data/npz.py
      - pdc/data/retarget.py
      - pdc/data/rotations.py
      - pdc/data/safe_npz.py
      - pdc/eval/__init__.py
      - pdc/eval/headline.py
      - pdc/humanoid/__init__.py
      - pdc/humanoid/builder.py
      - pdc/humanoid/kinematics.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
      - pdc/io.py
      - ${data.amass}
      - ${data.grab}
    params:
      - retarget
      - data
    outs:
      - data/processed/motions/motions.npz
      - data/processed/motions/stats.json:   # every count, the dropped clips
          cache: false
    metrics:
      - metrics/retarget.json:               # the headline (pdc.eval.headline)
          cache: false

  extract_pregrasps:
    cmd: >-
      python stages/extract_pregrasps.py --grab ${data.grab}
      --objects-out data/processed/objects --pregrasps-out data/processed/pregrasps
      --cache data/cache/coacd --metrics metrics/extract_pregrasps.json
    deps:
      - stages/extract_pregrasps.py
      - pdc/__init__.py
      - pdc/assets
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/amass.py
      - pdc/data/grab.py
      - pdc/data/grab_ids.py
      - pdc/data/npz.py
      - pdc/data/pregrasp.py
      - pdc/data/pregrasp_build.py
      - pdc/data/retarget.py
      - pdc/data/rotations.py
      - pdc/data/safe_npz.py
      - pdc/eval/__init__.py
      - pdc/eval/headline.py
      - pdc/humanoid/__init__.py
      - pdc/humanoid/builder.py
      - pdc/humanoid/kinematics.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
      - pdc/io.py
      - ${data.grab}
    params:
      - extract_pregrasps
      - data
    outs:
      - data/processed/objects
      - data/processed/pregrasps/pregrasps.npz
      - data/processed/pregrasps/stats.json:   # every count, the dropped sequences
          cache: false
      - data/cache/coacd:
          persist: true   # CoACD results by mesh hash; survives reruns
    metrics:
      - metrics/extract_pregrasps.json:        # the headline (pdc.eval.headline)
          cache: false

  synth_kitchens:
    cmd: >-
      python stages/synth_kitchens.py --out data/processed/kitchens
      --metrics metrics/synth_kitchens.json
    deps:
      - stages/synth_kitchens.py
      - pdc/__init__.py
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/rotations.py
      - pdc/envs/__init__.py
      - pdc/envs/arrays.py
      - pdc/eval/__init__.py
      - pdc/eval/headline.py
      - pdc/humanoid/__init__.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
      - pdc/io.py
      - pdc/scenes/__init__.py
      - pdc/scenes/build.py
      - pdc/scenes/config.py
      - pdc/scenes/generate.py
      - pdc/scenes/mjcf.py
      - pdc/scenes/palette.py
      - pdc/scenes/sampling.py
      - pdc/scenes/tabletop.py
      - pdc/scenes/urdf.py
      - pdc/sim
      - pdc/vision/__init__.py
      - pdc/vision/factory.py
      - pdc/vision/overlays.py
      - pdc/vision/render.py
      - pdc/vision/view.py
      - pdc/vision/warp_render.py
    params:
      - synth_kitchens
    outs:
      - data/processed/kitchens   # its stats.json: every count, timings, retries, the config
    metrics:
      - metrics/synth_kitchens.json:   # the headline (pdc.eval.headline)
          cache: false

  train_imitator:
    cmd: >-
      python stages/train_imitator.py --motions data/processed/motions/motions.npz
      --checkpoints checkpoints/phc_x --out models/phc_x --metrics metrics/phc_x.json
      --details metrics/phc_x_details.json --plots metrics/phc_x_train.csv
    deps:
      - stages/train_imitator.py
      - pdc/__init__.py
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/motionlib.py
      - pdc/data/npz.py
      - pdc/data/rotations.py
      - pdc/envs/__init__.py
      - pdc/envs/arrays.py
      - pdc/envs/imitation.py
      - pdc/envs/imitation_terms.py
      - pdc/envs/observations.py
      - pdc/envs/terms.py
      - pdc/eval/__init__.py
      - pdc/eval/headline.py
      - pdc/eval/imitation.py
      - pdc/humanoid/__init__.py
      - pdc/humanoid/builder.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
      - pdc/io.py
      - pdc/models/__init__.py
      - pdc/models/mlp.py
      - pdc/rl/__init__.py
      - pdc/rl/actor_critic.py
      - pdc/rl/checkpoint.py
      - pdc/rl/config.py
      - pdc/rl/distributed.py
      - pdc/rl/health.py
      - pdc/rl/history.py
      - pdc/rl/normalizer.py
      - pdc/rl/ppo.py
      - pdc/rl/progress.py
      - pdc/rl/recurrent.py
      - pdc/rl/runner.py
      - pdc/rl/storage.py
      - pdc/rl/vecenv.py
      - pdc/sim
      - pdc/train/__init__.py
      - pdc/train/imitator.py
      - pdc/train/policy_io.py
      - pdc/train/provenance.py
      - pdc/train/resume.py
      - data/processed/motions/motions.npz
    params:
      - train_imitator
    outs:
      - checkpoints/phc_x:
          persist: true   # resume from here; delete it to train from scratch
      - models/phc_x
      - metrics/phc_x_details.json:   # every figure of the evaluation
          cache: false
    metrics:
      - metrics/phc_x.json:           # the headline rows (pdc.eval.headline)
          cache: false
      - metrics/phc_x_untrained.json:
          cache: false
    plots:
      - metrics/phc_x_train.csv:
          cache: false
          x: samples
          y: episode/return

  distill_prior:
    cmd: >-
      python stages/distill_prior.py --teacher models/phc_x
      --motions data/processed/motions/motions.npz --checkpoints checkpoints/pulse_x
      --out models/pulse_x --metrics metrics/pulse_x.json --details metrics/pulse_x_details.json
      --plots metrics/pulse_x_train.csv
    deps:
      - stages/distill_prior.py
      - pdc/__init__.py
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/motionlib.py
      - pdc/data/npz.py
      - pdc/data/rotations.py
      - pdc/envs/__init__.py
      - pdc/envs/arrays.py
      - pdc/envs/imitation.py
      - pdc/envs/imitation_terms.py
      - pdc/envs/latent.py
      - pdc/envs/observations.py
      - pdc/envs/reference_noise.py
      - pdc/envs/residual_basis.py
      - pdc/envs/terms.py
      - pdc/eval/__init__.py
      - pdc/eval/authority.py
      - pdc/eval/headline.py
      - pdc/eval/imitation.py
      - pdc/eval/standing.py
      - pdc/humanoid/__init__.py
      - pdc/humanoid/builder.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
      - pdc/io.py
      - pdc/models/__init__.py
      - pdc/models/mlp.py
      - pdc/models/pulse.py
      - pdc/rl/__init__.py
      - pdc/rl/actor_critic.py
      - pdc/rl/checkpoint.py
      - pdc/rl/config.py
      - pdc/rl/dagger.py
      - pdc/rl/distributed.py
      - pdc/rl/health.py
      - pdc/rl/history.py
      - pdc/rl/normalizer.py
      - pdc/rl/ppo.py
      - pdc/rl/progress.py
      - pdc/rl/recurrent.py
      - pdc/rl/runner.py
      - pdc/rl/storage.py
      - pdc/rl/vecenv.py
      - pdc/sim
      - pdc/train/__init__.py
      - pdc/train/imitator.py
      - pdc/train/policy_io.py
      - pdc/train/prior.py
      - pdc/train/prior_config.py
      - pdc/train/provenance.py
      - pdc/train/resume.py
      - models/phc_x
      - data/processed/motions/motions.npz
    params:
      - distill_prior
    outs:
      - checkpoints/pulse_x:
          persist: true   # resume from here; delete it to distill from scratch
      - models/pulse_x
      - metrics/pulse_x_details.json:   # every figure of the evaluation
          cache: false
    metrics:
      - metrics/pulse_x.json:           # the headline row (pdc.eval.headline)
          cache: false
    plots:
      - metrics/pulse_x_train.csv:
          cache: false
          x: samples
          y: dagger/action_mse

  plan_demos:
    cmd: >-
      python stages/plan_demos.py --scene data/processed/kitchens/tabletop
      --objects data/processed/objects --pregrasps data/processed/pregrasps/pregrasps.npz
      --motions data/processed/motions/motions.npz --prior models/pulse_x
      --work data/cache/demos --out data/processed/demos --metrics metrics/plan_demos.json
    deps:
      - stages/plan_demos.py
      - pdc/__init__.py
      - pdc/assets/__init__.py
      - pdc/assets/mjcf.py
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/grab_ids.py
      - pdc/data/mini
      - pdc/data/motionlib.py
      - pdc/data/npz.py
      - pdc/data/rotations.py
      - pdc/envs/__init__.py
      - pdc/envs/arrays.py
      - pdc/envs/decisions.py
      - pdc/envs/grip.py
      - pdc/envs/imitation.py
      - pdc/envs/imitation_terms.py
      - pdc/envs/latent.py
      - pdc/envs/observations.py
      - pdc/envs/residual_basis.py
      - pdc/envs/schedule.py
      - pdc/envs/tabletop.py
      - pdc/envs/tabletop_config.py
      - pdc/envs/tabletop_episodes.py
      - pdc/envs/tabletop_scene.py
      - pdc/envs/tabletop_starts.py
      - pdc/envs/tabletop_terms.py
      - pdc/envs/tabletop_view.py
      - pdc/envs/terms.py
      - pdc/eval/__init__.py
      - pdc/eval/headline.py
      - pdc/eval/imitation.py
      - pdc/eval/tabletop.py
      - pdc/humanoid/__init__.py
      - pdc/humanoid/builder.py
      - pdc/humanoid/kinematics.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
      - pdc/io.py
      - pdc/models/__init__.py
      - pdc/models/mlp.py
      - pdc/models/pulse.py
      - pdc/plan
      - pdc/rl/__init__.py
      - pdc/rl/actor_critic.py
      - pdc/rl/checkpoint.py
      - pdc/rl/config.py
      - pdc/rl/distributed.py
      - pdc/rl/health.py
      - pdc/rl/history.py
      - pdc/rl/normalizer.py
      - pdc/rl/ppo.py
      - pdc/rl/progress.py
      - pdc/rl/recurrent.py
      - pdc/rl/runner.py
      - pdc/rl/storage.py
      - pdc/rl/vecenv.py
      - pdc/scenes/__init__.py
      - pdc/scenes/load.py
      - pdc/sim
      - pdc/train/__init__.py
      - pdc/train/demo_learning.py
      - pdc/train/imitator.py
      - pdc/train/oracle.py
      - pdc/train/policy_io.py
      - pdc/train/provenance.py
      - pdc/train/resume.py
      - pdc/vision/__init__.py
      - pdc/vision/factory.py
      - pdc/vision/overlays.py
      - pdc/vision/render.py
      - pdc/vision/view.py
      - pdc/vision/warp_render.py
      - data/processed/kitchens/tabletop
      - data/processed/objects
      - data/processed/pregrasps/pregrasps.npz
      - data/processed/motions/motions.npz
      - models/pulse_x
    params:
      - plan_demos
      - train_oracle.env
    outs:
      - data/cache/demos:
          persist: true   # finished demonstrations, per params-and-inputs key; survive reruns
      - data/processed/demos/demos.npz
      - data/processed/demos/stats.json:   # counts, rates, costs per object, the config
          cache: false
    metrics:
      - metrics/plan_demos.json:           # the headline (pdc.eval.headline)
          cache: false
  train_oracle:
    cmd: >-
      python stages/train_oracle.py --scene data/processed/kitchens/tabletop
      --objects data/processed/objects --pregrasps data/processed/pregrasps/pregrasps.npz
      --motions data/processed/motions/motions.npz --prior models/pulse_x
      --checkpoints checkpoints/tabletop_state --out models/tabletop_state
      --metrics metrics/tabletop_state.json --details metrics/tabletop_state_details.json
      --plots metrics/tabletop_state_train.csv --demos data/processed/demos/demos.npz
    deps:
      - stages/train_oracle.py
      - pdc/__init__.py
      - pdc/assets/__init__.py
      - pdc/assets/mjcf.py
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/grab_ids.py
      - pdc/data/mini
      - pdc/data/motionlib.py
      - pdc/data/npz.py
      - pdc/data/rotations.py
      - pdc/envs/__init__.py
      - pdc/envs/arrays.py
      - pdc/envs/decisions.py
      - pdc/envs/grip.py
      - pdc/envs/imitation.py
      - pdc/envs/imitation_terms.py
      - pdc/envs/latent.py
      - pdc/envs/observations.py
      - pdc/envs/residual_basis.py
      - pdc/envs/schedule.py
      - pdc/envs/tabletop.py
      - pdc/envs/tabletop_config.py
      - pdc/envs/tabletop_episodes.py
      - pdc/envs/tabletop_scene.py
      - pdc/envs/tabletop_starts.py
      - pdc/envs/tabletop_terms.py
      - pdc/envs/tabletop_view.py
      - pdc/envs/terms.py
      - pdc/eval/__init__.py
      - pdc/eval/headline.py
      - pdc/eval/imitation.py
      - pdc/eval/tabletop.py
      - pdc/humanoid/__init__.py
      - pdc/humanoid/builder.py
      - pdc/humanoid/kinematics.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
      - pdc/io.py
      - pdc/models/__init__.py
      - pdc/models/mlp.py
      - pdc/models/pulse.py
      - pdc/plan
      - pdc/rl/__init__.py
      - pdc/rl/actor_critic.py
      - pdc/rl/checkpoint.py
      - pdc/rl/config.py
      - pdc/rl/distributed.py
      - pdc/rl/health.py
      - pdc/rl/history.py
      - pdc/rl/normalizer.py
      - pdc/rl/ppo.py
      - pdc/rl/progress.py
      - pdc/rl/recurrent.py
      - pdc/rl/runner.py
      - pdc/rl/storage.py
      - pdc/rl/vecenv.py
      - pdc/scenes/__init__.py
      - pdc/scenes/load.py
      - pdc/sim
      - pdc/train/__init__.py
      - pdc/train/demo_learning.py
      - pdc/train/imitator.py
      - pdc/train/oracle.py
      - pdc/train/policy_io.py
      - pdc/train/provenance.py
      - pdc/train/resume.py
      - pdc/vision/__init__.py
      - pdc/vision/factory.py
      - pdc/vision/overlays.py
      - pdc/vision/render.py
      - pdc/vision/view.py
      - pdc/vision/warp_render.py
      - data/processed/kitchens/tabletop
      - data/processed/objects
      - data/processed/pregrasps/pregrasps.npz
      - data/processed/motions/motions.npz
      - models/pulse_x
      - data/processed/demos/demos.npz
    params:
      - train_oracle
    outs:
      - checkpoints/tabletop_state:
          persist: true   # resume from here; delete it to train from scratch
      - models/tabletop_state
      - metrics/tabletop_state_details.json:   # every figure of the evaluation
          cache: false
    metrics:
      - metrics/tabletop_state.json:           # the headline rows (pdc.eval.headline)
          cache: false
      - metrics/tabletop_state_untrained.json:
          cache: false
    plots:
      - metrics/tabletop_state_train.csv:
          cache: false
          x: samples
          y: episode/return
  train_tabletop:
    cmd: >-
      python stages/train_tabletop.py --scene data/processed/kitchens/tabletop
      --objects data/processed/objects --pregrasps data/processed/pregrasps/pregrasps.npz
      --motions data/processed/motions/motions.npz --prior models/pulse_x
      --checkpoints checkpoints/tabletop_${train_tabletop.model.modality}
      --out models/tabletop_${train_tabletop.model.modality}
      --metrics metrics/tabletop_${train_tabletop.model.modality}.json
      --details metrics/tabletop_${train_tabletop.model.modality}_details.json
      --plots metrics/tabletop_${train_tabletop.model.modality}_train.csv
    deps:
      - stages/train_tabletop.py
      - pdc/__init__.py
      - pdc/assets/__init__.py
      - pdc/assets/mjcf.py
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/grab_ids.py
      - pdc/data/mini
      - pdc/data/motionlib.py
      - pdc/data/npz.py
      - pdc/data/rotations.py
      - pdc/envs/__init__.py
      - pdc/envs/arrays.py
      - pdc/envs/decisions.py
      - pdc/envs/grip.py
      - pdc/envs/imitation.py
      - pdc/envs/imitation_terms.py
      - pdc/envs/latent.py
      - pdc/envs/observations.py
      - pdc/envs/residual_basis.py
      - pdc/envs/schedule.py
      - pdc/envs/tabletop.py
      - pdc/envs/tabletop_config.py
      - pdc/envs/tabletop_episodes.py
      - pdc/envs/tabletop_scene.py
      - pdc/envs/tabletop_starts.py
      - pdc/envs/tabletop_terms.py
      - pdc/envs/tabletop_view.py
      - pdc/envs/tabletop_visual.py
      - pdc/envs/terms.py
      - pdc/eval/__init__.py
      - pdc/eval/headline.py
      - pdc/eval/imitation.py
      - pdc/eval/tabletop.py
      - pdc/humanoid/__init__.py
      - pdc/humanoid/builder.py
      - pdc/humanoid/kinematics.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
      - pdc/io.py
      - pdc/models
      - pdc/plan
      - pdc/rl/__init__.py
      - pdc/rl/actor_critic.py
      - pdc/rl/checkpoint.py
      - pdc/rl/config.py
      - pdc/rl/distributed.py
      - pdc/rl/health.py
      - pdc/rl/history.py
      - pdc/rl/normalizer.py
      - pdc/rl/ppo.py
      - pdc/rl/progress.py
      - pdc/rl/recurrent.py
      - pdc/rl/runner.py
      - pdc/rl/storage.py
      - pdc/rl/vecenv.py
      - pdc/scenes/__init__.py
      - pdc/scenes/load.py
      - pdc/sim
      - pdc/train/__init__.py
      - pdc/train/demo_learning.py
      - pdc/train/imitator.py
      - pdc/train/oracle.py
      - pdc/train/policy_io.py
      - pdc/train/provenance.py
      - pdc/train/resume.py
      - pdc/train/tabletop.py
      - pdc/vision/__init__.py
      - pdc/vision/factory.py
      - pdc/vision/overlays.py
      - pdc/vision/render.py
      - pdc/vision/view.py
      - pdc/vision/warp_render.py
      - data/processed/kitchens/tabletop
      - data/processed/objects
      - data/processed/pregrasps/pregrasps.npz
      - data/processed/motions/motions.npz
      - models/pulse_x
    params:
      - train_tabletop
    outs:
      - checkpoints/tabletop_${train_tabletop.model.modality}:
          persist: true   # resume from here; delete it to train from scratch
      - models/tabletop_${train_tabletop.model.modality}
      - metrics/tabletop_${train_tabletop.model.modality}_details.json:   # every figure
          cache: false
    metrics:
      - metrics/tabletop_${train_tabletop.model.modality}.json:           # the headline rows
          cache: false
      - metrics/tabletop_${train_tabletop.model.modality}_untrained.json:
          cache: false
    plots:
      - metrics/tabletop_${train_tabletop.model.modality}_train.csv:
          cache: false
          x: samples
          y: episode/return


  train_kitchen:
    cmd: >-
      python stages/train_kitchen.py --kitchens data/processed/kitchens
      --objects data/processed/objects --pregrasps data/processed/pregrasps/pregrasps.npz
      --motions data/processed/motions/motions.npz --prior models/pulse_x
      --tabletop models/tabletop_${train_kitchen.warm_start}
      --checkpoints checkpoints/kitchen --out models/kitchen --metrics metrics/kitchen.json
      --details metrics/kitchen_details.json --plots metrics/kitchen_train.csv
    deps:
      - stages/train_kitchen.py
      - pdc/__init__.py
      - pdc/assets/__init__.py
      - pdc/assets/mjcf.py
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/grab_ids.py
      - pdc/data/mini
      - pdc/data/motionlib.py
      - pdc/data/npz.py
      - pdc/data/rotations.py
      - pdc/envs/__init__.py
      - pdc/envs/arrays.py
      - pdc/envs/decisions.py
      - pdc/envs/grip.py
      - pdc/envs/imitation.py
      - pdc/envs/imitation_terms.py
      - pdc/envs/kitchen.py
      - pdc/envs/kitchen_episodes.py
      - pdc/envs/kitchen_scene.py
      - pdc/envs/kitchen_terms.py
      - pdc/envs/kitchen_view.py
      - pdc/envs/latent.py
      - pdc/envs/multi_scene.py
      - pdc/envs/observations.py
      - pdc/envs/residual_basis.py
      - pdc/envs/schedule.py
      - pdc/envs/tabletop.py
      - pdc/envs/tabletop_config.py
      - pdc/envs/tabletop_episodes.py
      - pdc/envs/tabletop_scene.py
      - pdc/envs/tabletop_starts.py
      - pdc/envs/tabletop_terms.py
      - pdc/envs/tabletop_view.py
      - pdc/envs/tabletop_visual.py
      - pdc/envs/terms.py
      - pdc/eval/__init__.py
      - pdc/eval/headline.py
      - pdc/eval/imitation.py
      - pdc/eval/kitchen.py
      - pdc/eval/tabletop.py
      - pdc/humanoid/__init__.py
      - pdc/humanoid/builder.py
      - pdc/humanoid/kinematics.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
      - pdc/io.py
      - pdc/models
      - pdc/plan
      - pdc/rl/__init__.py
      - pdc/rl/actor_critic.py
      - pdc/rl/checkpoint.py
      - pdc/rl/config.py
      - pdc/rl/distributed.py
      - pdc/rl/health.py
      - pdc/rl/history.py
      - pdc/rl/normalizer.py
      - pdc/rl/ppo.py
      - pdc/rl/progress.py
      - pdc/rl/recurrent.py
      - pdc/rl/runner.py
      - pdc/rl/storage.py
      - pdc/rl/vecenv.py
      - pdc/scenes/__init__.py
      - pdc/scenes/load.py
      - pdc/sim
      - pdc/train/__init__.py
      - pdc/train/demo_learning.py
      - pdc/train/imitator.py
      - pdc/train/kitchen.py
      - pdc/train/oracle.py
      - pdc/train/policy_io.py
      - pdc/train/provenance.py
      - pdc/train/resume.py
      - pdc/train/tabletop.py
      - pdc/vision/__init__.py
      - pdc/vision/factory.py
      - pdc/vision/overlays.py
      - pdc/vision/render.py
      - pdc/vision/view.py
      - pdc/vision/warp_render.py
      - data/processed/kitchens
      - data/processed/objects
      - data/processed/pregrasps/pregrasps.npz
      - data/processed/motions/motions.npz
      - models/pulse_x
      - models/tabletop_${train_kitchen.warm_start}
    params:
      - train_kitchen
    outs:
      - checkpoints/kitchen:
          persist: true   # resume from here; delete it to train from scratch
      - models/kitchen
      - metrics/kitchen_details.json:   # every figure of the evaluation
          cache: false
    metrics:
      # the headline rows (pdc.eval.headline): <scenes>_<objects> splits
      - metrics/kitchen_train_train.json:
          cache: false
      - metrics/kitchen_train_test.json:
          cache: false
      - metrics/kitchen_test_train.json:
          cache: false
      - metrics/kitchen_test_test.json:
          cache: false
    plots:
      - metrics/kitchen_train.csv:
          cache: false
          x: samples
          y: episode/return

  evaluate:
    cmd: >-
      python stages/evaluate.py --models models --train-metrics metrics
      --metrics metrics/eval_{task}.json --details metrics/eval_{task}_details.json
      --reports reports
      --scene data/processed/kitchens/tabletop --objects data/processed/objects
      --pregrasps data/processed/pregrasps/pregrasps.npz
      --motions data/processed/motions/motions.npz --prior models/pulse_x
      --kitchens data/processed/kitchens
    deps:
      - stages/evaluate.py
      - pdc/__init__.py
      - pdc/assets/__init__.py
      - pdc/assets/mjcf.py
      - pdc/config.py
      - pdc/data/__init__.py
      - pdc/data/grab_ids.py
      - pdc/data/mini
      - pdc/data/motionlib.py
      - pdc/data/npz.py
      - pdc/data/rotations.py
      - pdc/envs
      - pdc/eval
      - pdc/humanoid/__init__.py
      - pdc/humanoid/builder.py
      - pdc/humanoid/kinematics.py
      - pdc/humanoid/skeleton.py
      - pdc/humanoid/smplx_model.py
      - pdc/io.py
      - pdc/models
      - pdc/plan
      - pdc/rl/__init__.py
      - pdc/rl/actor_critic.py
      - pdc/rl/checkpoint.py
      - pdc/rl/config.py
      - pdc/rl/dagger.py
      - pdc/rl/distributed.py
      - pdc/rl/health.py
      - pdc/rl/history.py
      - pdc/rl/normalizer.py
      - pdc/rl/ppo.py
      - pdc/rl/progress.py
      - pdc/rl/recurrent.py
      - pdc/rl/runner.py
      - pdc/rl/storage.py
      - pdc/rl/vecenv.py
      - pdc/scenes/__init__.py
      - pdc/scenes/load.py
      - pdc/sim
      - pdc/train
      - pdc/vision/__init__.py
      - pdc/vision/factory.py
      - pdc/vision/overlays.py
      - pdc/vision/render.py
      - pdc/vision/view.py
      - pdc/vision/warp_render.py
      - data/processed/kitchens
      - data/processed/objects
      - data/processed/pregrasps/pregrasps.npz
      - data/processed/motions/motions.npz
      - models/phc_x
      - models/pulse_x
      - models/tabletop_state
      - models/tabletop_${train_tabletop.model.modality}
      - metrics/phc_x_details.json
      - metrics/phc_x_train.csv
      - metrics/pulse_x_details.json
      - metrics/pulse_x_train.csv
      - metrics/tabletop_state_details.json
      - metrics/tabletop_state_train.csv
      - metrics/tabletop_${train_tabletop.model.modality}_details.json
      - metrics/tabletop_${train_tabletop.model.modality}_train.csv
      - models/kitchen
      - metrics/kitchen_details.json
      - metrics/kitchen_train.csv
    params:
      - evaluate
    outs:
      - reports   # report.md, videos/<model>.mp4, logs/<model>.mcap
      # every figure of each task (what the report reads)
      - metrics/eval_imitation_details.json:
          cache: false
      - metrics/eval_prior_details.json:
          cache: false
      - metrics/eval_tabletop_details.json:
          cache: false
      - metrics/eval_kitchen_details.json:
          cache: false
    metrics:   # the headline rows of each task (pdc.eval.headline)
      - metrics/eval_imitation.json:
          cache: false
      - metrics/eval_prior.json:
          cache: false
      - metrics/eval_tabletop_state_train.json:
          cache: false
      - metrics/eval_tabletop_state_test.json:
          cache: false
      - metrics/eval_tabletop_${train_tabletop.model.modality}_train.json:
          cache: false
      - metrics/eval_tabletop_${train_tabletop.model.modality}_test.json:
          cache: false
      - metrics/eval_kitchen_train_train.json:
          cache: false
      - metrics/eval_kitchen_train_test.json:
          cache: false
      - metrics/eval_kitchen_test_train.json:
          cache: false
      - metrics/eval_kitchen_test_test.json:
          cache: false

# Training curves (`dvc plots show`): success and reward against samples for each training stage.
plots:
  - imitator_return:
      title: "PHC-X imitator: episode return"
      x: samples
      y:
        metrics/phc_x_train.csv: episode/return
  - imitator_body_error:
      title: "PHC-X imitator: mean body-position error (m)"
      x: samples
      y:
        metrics/phc_x_train.csv: metrics/mean_body_error_m
  - prior_action_mse:
      title: "PULSE-X prior: DAgger action MSE"
      x: samples
      y:
        metrics/pulse_x_train.csv: dagger/action_mse
  - prior_episode_length:
      title: "PULSE-X prior: episode length (steps)"
      x: samples
      y:
        metrics/pulse_x_train.csv: episode/length
  - tabletop_success:
      title: "Tabletop: success rate (state oracle, visual policy)"
      x: samples
      y:
        metrics/tabletop_state_train.csv: episode/success
        metrics/tabletop_${train_tabletop.model.modality}_train.csv: episode/success
  - tabletop_return:
      title: "Tabletop: episode return (state oracle, visual policy)"
      x: samples
      y:
        metrics/tabletop_state_train.csv: episode/return
        metrics/tabletop_${train_tabletop.model.modality}_train.csv: episode/return
  - kitchen_success:
      title: "Kitchen: search and transport success (per segment)"
      x: samples
      y:
        metrics/kitchen_train.csv: [episode/search, episode/traj, episode/drawer]
  - kitchen_return:
      title: "Kitchen: episode return"
      x: samples
      y:
        metrics/kitchen_train.csv: episode/return
