# Generated from conf/ by `python -m walkvae.config` (or dvc exp run -S). Do not edit by hand.
data:
  name: cmu
  sources:
    cmu:
      root: ../shared/mocap/cmu
      glob: '*.bvh'
      rig: cmu_motionbuilder
      unit_scale: 0.056444
      fps: null
      tpose: auto
      index: ../shared/mocap/cmu/INDEX.tsv
      categories:
      - walk
      - walk_turn
      - walk_uneven
      - walk_mixed_fwd_back_side
      - walk_to_run
      clips: null
      subject_pattern: ^(\d+)_
skeleton: {}
retarget: {}
features: {}
model: {}
trainer: {}
train: {}
analysis: {}
synthesis: {}
app: {}
paths:
  mocap_root: ../shared/mocap
  data: data
  models: models
  reports: reports
ingest:
  out_dir: data/ingest
  manifest: data/ingest/manifest.json
  tpose_arm_max_elevation_deg: 20.0
  tpose_jump_deg: 15.0
resample:
  fps: 60.0
  out_dir: data/resample
