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
