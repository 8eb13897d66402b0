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
model:
  _target_: walkvae.models.conv_vae.ConvVAE
  n_frames: 61
  n_channels: 66
  latent_dim: 20
  filter_width: 25
  channels:
  - 32
  - 64
  - 64
  dropout: 0.2
  variational: true
trainer:
  _target_: lightning.Trainer
  accelerator: cpu
  devices: 1
  max_epochs: 200
  precision: 32-true
  check_val_every_n_epoch: 1
  num_sanity_val_steps: 0
  log_every_n_steps: 50
  enable_progress_bar: false
  enable_model_summary: false
  deterministic: false
  gradient_clip_val: null
train:
  seed: 0
  num_threads: null
  data:
    windows: data/normalize/windows.npz
    stats: data/normalize/stats.npz
    batch_size: 64
    num_workers: 0
    max_train_windows: null
  loss:
    alpha: 1.0
    gamma: 1.0e-07
  beta:
    max: 0.001
    midpoint: 60
    steepness: 0.08
    unit: epoch
  optimizer:
    _target_: torch.optim.Adam
    _partial_: true
    lr: 0.001
  out_dir: models/vae
  metrics_file: reports/train_metrics.json
  ckpt_root: models/checkpoints
  resume: true
  mlflow:
    tracking_uri: null
    artifact_root: null
    experiment: walkvae
    run_name: null
    log_model: true
    tags: {}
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
