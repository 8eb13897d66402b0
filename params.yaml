# Generated from conf/ by `python -m walkvae.config` (or dvc exp run -S). Do not edit by hand.
data:
  name: synthetic
  ingest_dep: data/synthetic
  sources:
    synthetic:
      root: data/synthetic
      glob: '*.bvh'
      rig: cmu_motionbuilder
      unit_scale: 0.056444
      fps: null
      tpose: false
      index: data/synthetic/INDEX.tsv
      categories:
      - walk
      - walk_turn
      clips: null
      subject_pattern: ^(syn\d+)_
      category_pattern: null
features:
  splits:
    sources:
      synthetic:
        train:
        - syn01
        - syn02
        - syn04
        - syn05
        - syn07
        - syn08
        val:
        - syn03
        test:
        - syn06
      cmu:
        train:
        - '02'
        - '03'
        - '06'
        - '07'
        - 09
        - '10'
        - '127'
        - '17'
        - '26'
        - '27'
        - '35'
        val:
        - '12'
        - '32'
        test:
        - '05'
        - '16'
        - '29'
        - '49'
    unlisted: hash
    hash_fractions:
      val: 0.15
      test: 0.15
  in_dir: data/retarget
  out_dir: data/features
  fps: 60.0
  facing_sigma_s: 0.333
  ground_percentile: 5.0
  joints:
    root: Hips
    left_shoulder: LeftArm
    right_shoulder: RightArm
    left_hip: LeftUpLeg
    right_hip: RightUpLeg
    left_foot:
    - LeftFoot
    - LeftToeBase
    right_foot:
    - RightFoot
    - RightToeBase
  contacts:
    heights:
    - 0.06
    - 0.04
    speed: 0.5
    local_ground_s: 1.0
    min_contact_s: 0.05
    min_gap_s: 0.05
  window:
    length: 61
    stride: 10
  normalize:
    in_path: data/features/windows.npz
    out_dir: data/normalize
    fit_split: train
    std_floor: 0.001
skeleton:
  name: common21
  joints:
  - name: Hips
    parent: null
    offset:
    - 0.0
    - 0.0
    - 0.0
  - name: LeftUpLeg
    parent: Hips
    offset:
    - 0.089
    - -0.1012
    - 0.0416
  - name: LeftLeg
    parent: LeftUpLeg
    offset:
    - 0.137
    - -0.3764
    - 0.0
  - name: LeftFoot
    parent: LeftLeg
    offset:
    - 0.1502
    - -0.4126
    - 0.0
  - name: LeftToeBase
    parent: LeftFoot
    offset:
    - 0.0107
    - -0.0294
    - 0.118
  - name: RightUpLeg
    parent: Hips
    offset:
    - -0.089
    - -0.1012
    - 0.0416
  - name: RightLeg
    parent: RightUpLeg
    offset:
    - -0.137
    - -0.3764
    - 0.0
  - name: RightFoot
    parent: RightLeg
    offset:
    - -0.1502
    - -0.4126
    - 0.0
  - name: RightToeBase
    parent: RightFoot
    offset:
    - -0.0107
    - -0.0294
    - 0.118
  - name: Spine
    parent: Hips
    offset:
    - 0.0
    - 0.1156
    - -0.0105
  - name: Spine1
    parent: Spine
    offset:
    - 0.0
    - 0.1161
    - -0.0001
  - name: Neck1
    parent: Spine1
    offset:
    - 0.0
    - 0.0976
    - 0.0085
  - name: Head
    parent: Neck1
    offset:
    - 0.0
    - 0.097
    - -0.016
  - name: LeftArm
    parent: Spine1
    offset:
    - 0.187
    - 0.062
    - -0.0126
  - name: LeftForeArm
    parent: LeftArm
    offset:
    - 0.2957
    - -0.0
    - -0.0
  - name: LeftHand
    parent: LeftForeArm
    offset:
    - 0.1844
    - 0.0
    - 0.0
  - name: LeftHandIndex1
    parent: LeftHand
    offset:
    - 0.0385
    - 0.0
    - 0.0
  - name: RightArm
    parent: Spine1
    offset:
    - -0.187
    - 0.062
    - -0.0126
  - name: RightForeArm
    parent: RightArm
    offset:
    - -0.2957
    - -0.0
    - -0.0
  - name: RightHand
    parent: RightForeArm
    offset:
    - -0.1844
    - 0.0
    - 0.0
  - name: RightHandIndex1
    parent: RightHand
    offset:
    - -0.0385
    - 0.0
    - 0.0
  ground:
    toe_height_m: 0.0291
    ankle_height_m: 0.0634
retarget:
  rigs:
    cmu_motionbuilder:
      joints:
        Hips: Hips
        LeftUpLeg: LeftUpLeg
        LeftLeg: LeftLeg
        LeftFoot: LeftFoot
        LeftToeBase: LeftToeBase
        RightUpLeg: RightUpLeg
        RightLeg: RightLeg
        RightFoot: RightFoot
        RightToeBase: RightToeBase
        Spine: Spine
        Spine1: Spine1
        Neck1: Neck1
        Head: Head
        LeftArm: LeftArm
        LeftForeArm: LeftForeArm
        LeftHand: LeftHand
        LeftHandIndex1:
        - LeftHandIndex1
        - LFingers
        RightArm: RightArm
        RightForeArm: RightForeArm
        RightHand: RightHand
        RightHandIndex1:
        - RightHandIndex1
        - RFingers
      required:
      - Hips
      - LeftUpLeg
      - LeftLeg
      - LeftFoot
      - LeftToeBase
      - RightUpLeg
      - RightLeg
      - RightFoot
      - RightToeBase
      - Spine
      - Spine1
      - Neck1
      - Head
      - LeftArm
      - LeftForeArm
      - LeftHand
      - RightArm
      - RightForeArm
      - RightHand
      rest_directions: {}
    bandai:
      joints:
        Hips: Hips
        LeftUpLeg: UpperLeg_L
        LeftLeg: LowerLeg_L
        LeftFoot: Foot_L
        LeftToeBase: Toes_L
        RightUpLeg: UpperLeg_R
        RightLeg: LowerLeg_R
        RightFoot: Foot_R
        RightToeBase: Toes_R
        Spine: Spine
        Spine1: Chest
        Neck1: Neck
        Head: Head
        LeftArm: UpperArm_L
        LeftForeArm: LowerArm_L
        LeftHand: Hand_L
        LeftHandIndex1:
          joint: Hand_L
          offset_m:
          - 0.04
          - 0.0
          - 0.0
        RightArm: UpperArm_R
        RightForeArm: LowerArm_R
        RightHand: Hand_R
        RightHandIndex1:
          joint: Hand_R
          offset_m:
          - -0.04
          - 0.0
          - 0.0
      required:
      - Hips
      - Spine
      - Chest
      - Neck
      - Head
      - UpperArm_L
      - LowerArm_L
      - Hand_L
      - UpperArm_R
      - LowerArm_R
      - Hand_R
      - UpperLeg_L
      - LowerLeg_L
      - Foot_L
      - Toes_L
      - UpperLeg_R
      - LowerLeg_R
      - Foot_R
      - Toes_R
      rest_directions:
        LeftToeBase:
        - 0.1525
        - -0.6227
        - 0.7675
        RightToeBase:
        - -0.1525
        - -0.6227
        - 0.7675
        LeftUpLeg:
        - 0.9471
        - -0.3152
        - 0.0604
        RightUpLeg:
        - -0.9471
        - -0.3152
        - 0.0604
        Spine:
        - 0.0
        - 0.9821
        - -0.1883
        Neck1:
        - 0.0
        - 1.0
        - -0.0011
        LeftArm:
        - 0.634
        - 0.7732
        - -0.016
        RightArm:
        - -0.634
        - 0.7732
        - -0.016
    cmu_daz:
      joints:
        Hips: hip
        LeftUpLeg: lThigh
        LeftLeg: lShin
        LeftFoot: lFoot
        LeftToeBase:
          end_site: lFoot
        RightUpLeg: rThigh
        RightLeg: rShin
        RightFoot: rFoot
        RightToeBase:
          end_site: rFoot
        Spine: abdomen
        Spine1: chest
        Neck1: neck
        Head: head
        LeftArm: lShldr
        LeftForeArm: lForeArm
        LeftHand: lHand
        LeftHandIndex1: lIndex1
        RightArm: rShldr
        RightForeArm: rForeArm
        RightHand: rHand
        RightHandIndex1: rIndex1
      required:
      - hip
      - abdomen
      - chest
      - neck
      - head
      - lShldr
      - lForeArm
      - lHand
      - rShldr
      - rForeArm
      - rHand
      - lThigh
      - lShin
      - lFoot
      - rThigh
      - rShin
      - rFoot
      rest_directions:
        LeftFoot:
        - 0.3234
        - -0.9369
        - -0.1324
        RightFoot:
        - -0.3234
        - -0.9369
        - -0.1324
        Head:
        - 0.0
        - 0.9855
        - 0.1699
        LeftHand:
        - 0.9538
        - 0.0327
        - 0.2986
        RightHand:
        - -0.9538
        - 0.0327
        - 0.2986
        LeftHandIndex1:
        - 0.8066
        - 0.0975
        - 0.583
        RightHandIndex1:
        - -0.8066
        - 0.0975
        - 0.583
  in_dir: data/resample
  out_dir: data/retarget
  report: data/retarget/report.json
  rig_dir: conf/rig
  ground_percentile: 5.0
  contact:
    height_m: 0.03
    speed_mps: 0.4
  ik:
    legs: true
    arms: false
    lower_root: true
    root_smooth_s: 0.1
  checks:
    pelvis_pitch_max_deg: 30.0
    pelvis_yaw_max_deg: 45.0
    facing_max_deg: 75.0
    legs_lateral_min_m: 0.0
    layout_max_deg: 25.0
    bone_direction_max_deg: 30.0
    contact_toe_height_m:
    - 0.0
    - 0.08
    below_ground_m: 0.03
    below_ground_max_fraction: 0.1
    scale_range:
    - 0.6
    - 1.6
    bone_length_ratio_range:
    - 0.3
    - 3.0
    min_bone_m: 0.02
    bind_legs_max_deg: 120.0
  plot:
    out: reports/plots/retarget.png
    clips:
      cmu: '02_01'
      bandai: dataset-1_walk_normal_001
    extra: {}
    frames: 6
    seconds: 1.2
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
  dropout: 0.0
  variational: true
  output_smoothing: 1.0
trainer:
  _target_: lightning.Trainer
  accelerator: cpu
  devices: 1
  max_epochs: 200
  precision: 32-true
  check_val_every_n_epoch: 1
  num_sanity_val_steps: 0
  log_every_n_steps: 50
  enable_model_summary: false
  deterministic: true
  gradient_clip_val: null
train:
  seed: 0
  num_threads: 1
  data:
    windows: data/normalize/windows.npz
    stats: data/normalize/stats.npz
    batch_size: 64
    num_workers: 0
    max_train_windows: null
    turning_balance: 0.0
    turning_bins: 8
  steps: null
  warmup_steps: 200
  lr_decay: cosine
  augment:
    mirror: false
  loss:
    alpha: 1.0
    gamma: 1.0e-07
    tc: 0.0
    root_weight: 10.0
    foot_skate:
      weight: 0.3
      prior_weight: 0.3
      prior_samples: normal
      prior_batch: 16
      prior_stance_weight: 0.1
      left_foot:
      - LeftFoot
      - LeftToeBase
      right_foot:
      - RightFoot
      - RightToeBase
      contact_heights:
      - 0.083
      - 0.049
      fps: 60.0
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
    register:
      name: walkvae
      alias: pipeline
    tags: {}
analysis:
  model_dir: models/vae
  windows: data/normalize/windows.npz
  stats: data/normalize/stats.npz
  batch_size: 512
  seed: 0
  tracking_uri: null
  artifact_path: model_dir
  pca:
    method: regression
    n_components: 3
    readout: quadratic
    readout_ridge: 0.001
    phase_free: true
    phase_dial: true
    phase_coupling: true
    decoded_refit:
      rounds: 2
      samples: 2000
      range: 2.0
    decouple:
      rounds: 3
      bases: 600
      values:
      - -2.0
      - -1.0
      - 0.0
      - 1.0
      - 2.0
      base_range: 2.0
      ridge: 0.05
      helpers: 8
    straighten:
      rounds: 4
      bases: 300
      values:
      - -2.0
      - -1.5
      - -1.0
      - -0.5
      - 0.0
      - 0.5
      - 1.0
      - 1.5
      - 2.0
      base_range: 2.0
      ridge: 0.05
      helpers: 8
      gain: 0.5
      monotone_tol_sd: 0.02
      monotone_slack: 0.02
    calibration:
      bases: 300
      values:
      - -2.0
      - -1.0
      - 0.0
      - 1.0
      - 2.0
      base_range: 2.0
    split: train
    max_windows: 20000
    out: models/vae/sliders.npz
  evaluate:
    splits:
    - test
    - val
    sources: null
    metrics: reports/metrics.json
    claims_table: reports/claims.md
    plots: reports/plots
    ae_model_dir: null
    max_windows: 4000
    fail_on_nan: false
    baseline:
      components:
      - 5
      - 20
      clip_mean: scalar
      max_train_windows: 8000
    latent:
      active_threshold: 0.01
    disentanglement:
      num_bins: 20
      binning: quantile
      null_permutations: 50
      groups_per_cell: 3
      max_points: 3000
      dci:
        model: gbt_regressor
        n_estimators: 50
        max_depth: 3
        num_bins: 20
        lasso_alpha: 0.01
    claims:
      base_points: 500
      base_range: 2.0
      sweep_values:
      - -2.0
      - -1.5
      - -1.0
      - -0.5
      - 0.0
      - 0.5
      - 1.0
      - 1.5
      - 2.0
      monotone_tol_sd: 0.02
      phase_dial: true
      bootstrap: 200
      null_permutations: 50
      thresholds:
        change_sd: 1.0
        sign_agreement: 0.95
        monotone: 0.9
        off_target_sd: 0.25
        turning_rho: 0.7
        leg_ratio: 3.0
        lead_flip: 0.9
        partial_rho_own: 0.5
        partial_rho_other: 0.2
        identifiable_r: 0.5
        cv: 0.5
        vae_over_ae_mpjpe: 1.5
        recon_r: 0.8
        recon_sd_ratio:
        - 0.8
        - 1.25
        skating_over_real: 1.2
        bone_std_cm: 0.5
        acceleration_rel: 0.3
    quality:
      samples: 500
      range: 2.0
      contact_heights:
      - 0.083
      - 0.049
    plots_cfg:
      grid_values:
      - -2.0
      - -1.0
      - 0.0
      - 1.0
      - 2.0
      strip_frames:
      - 0
      - 15
      - 30
      - 45
      - 60
      gif_fps: 20
      gif_extreme: 2.0
synthesis:
  fps: 60.0
  slider_range: 3.0
  latent_range: 4.0
  blend_frames: 12
  match_leading_leg: auto
  rigid_bones: true
  torch_threads: 1
  export:
    unit_scale: 1.0
    rotation_channels:
    - Zrotation
    - Xrotation
    - Yrotation
    end_site_fraction: 0.5
    twist_min_sine: 0.2
synthetic:
  out_dir: data/synthetic
  plot: reports/plots/synthetic.png
  seed: 0
  clips: 240
  fps: 120.0
  duration_s:
  - 3.0
  - 5.0
  unit_scale: 0.056444
  subjects:
    syn01:
      torso: 0.92
      arms: 0.94
      width: 0.95
    syn02:
      torso: 0.96
      arms: 1.06
      width: 1.04
    syn03:
      torso: 1.0
      arms: 0.98
      width: 0.92
    syn04:
      torso: 1.04
      arms: 1.02
      width: 1.08
    syn05:
      torso: 1.08
      arms: 0.96
      width: 1.0
    syn06:
      torso: 0.94
      arms: 1.08
      width: 1.02
    syn07:
      torso: 1.02
      arms: 0.92
      width: 0.97
    syn08:
      torso: 1.06
      arms: 1.04
      width: 1.05
  factors:
    step_length_m:
    - 0.45
    - 0.75
    cadence_steps_s:
    - 1.6
    - 2.2
    turning_deg_s: 40.0
    straight_fraction: 0.25
  style:
    stance_fraction: 0.6
    step_width: 0.1
    ankle_height: 0.062
    swing_clearance: 0.09
    toe_lift_deg: 10.0
    heel_rise_deg: 25.0
    heel_off: 0.6
    bob: 0.02
    sway: 0.02
    pelvis_yaw_deg: 5.0
    pelvis_roll_deg: 4.0
    lean_deg: 4.0
    head_pitch_deg: -4.0
    arm_drop_deg: 84.0
    arm_swing_deg_per_m: 30.0
    elbow_deg: 18.0
    elbow_swing: 0.6
    midstance_extension: 0.97
    max_extension: 0.985
  style_jitter: 0.15
app:
  host: 127.0.0.1
  allowed_hosts:
  - localhost
  - 127.0.0.1
  - ::1
  port: 8765
  model_dir: models/vae
  metrics: reports/metrics.json
  max_body_bytes: 262144
  max_clips: 240
  max_export_frames: 14640
  max_concurrent_exports: 1
  max_batch: 32
  workers: 1
  http: httptools
  loop: uvloop
  header_timeout_s: 10.0
  body_timeout_s: 20.0
  keep_alive_s: 5.0
  max_header_bytes: 16384
  max_connections: 1000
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
  tpose_blend_growth: 0.05
  tpose_blend_max_s: 0.1
  lead_in_root_speed_mps: 20.0
  bvh:
    max_depth: 64
    max_joints: 1000
    min_fps: 1.0
    max_fps: 1000.0
    max_abs_rotation_deg: 100000.0
    max_abs_length: 1000000.0
resample:
  fps: 60.0
  out_dir: data/resample
