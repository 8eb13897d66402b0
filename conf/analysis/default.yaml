# analysis settings: the pca stage (latent → sliders) and the evaluate stage (metrics, plots).
model_dir: ${paths.models}/vae
windows: ${paths.data}/normalize/windows.npz
stats: ${paths.data}/normalize/stats.npz
batch_size: 512
seed: 0
# MLflow: the model dir's mlflow_run.json names the run and its tracking URI; this is the fallback URI.
tracking_uri: null
artifact_path: model_dir  # where sliders.npz goes among the run's artifacts (beside the model files)

pca:
  # PCA of the latent means μ of (a random subset of) the training windows.
  n_components: 3
  split: train
  max_windows: 20000  # null = every window of the split
  out: ${analysis.model_dir}/sliders.npz

evaluate:
  splits: [test, val]  # the first one gives the top-level keys of metrics.json; the others go under <split>.*
  metrics: ${paths.reports}/metrics.json
  plots: ${paths.reports}/plots
  ae_model_dir: null  # a plain-autoencoder model dir (baseline.ae.*), null = none
  max_windows: 4000  # per split, random subset (null = all)
  fail_on_nan: false  # true: exit non-zero when any metric is NaN (always listed under failed_metrics)
  baseline:
    components: [5, 20]  # full-space PCA baselines (baseline.pca_full_<k>)
    clip_mean: scalar  # per-clip mean removed before the PCA: scalar | pose | none
    max_train_windows: 8000
  latent:
    active_threshold: 0.01
  disentanglement:
    factors: [step_left, step_right, turning_deg, speed]
    num_bins: 20
    train_fraction: 0.8  # DCI's own split of the evaluated windows when dci_fit_on = split
    dci_fit_on: train  # train: DCI's predictors fitted on the train split, informativeness on the evaluated split
    max_points: 3000
    dci:
      model: gbt_regressor  # gbt_regressor | gbt_classifier | lasso
      n_estimators: 50
      max_depth: 3
      num_bins: 20
      lasso_alpha: 0.01
  sliders:
    proxies: [step_left, step_right, turning_deg, speed, cadence, phase]  # phase: +1 left foot leads, -1 right
    consistency:
      base_points: 100  # random settings of the other sliders, N(0, 1) clipped to ±range
      range: 2.0
      at: 1.0  # the stepped slider's base value (away from 0: sliders 1-2 switch the leading leg at 0)
      delta: 0.5
  quality:
    samples: 500  # random slider settings N(0, 1) clipped to ±range
    range: 2.0
    # A foot joint is in contact (for foot skating) when below this height above the ground, ankle then
    # toe: the common skeleton's flat-foot heights (skeleton.ground: 0.063, 0.029 m) plus 2 cm.
    contact_heights: [0.083, 0.049]
  plots_cfg:
    grid_values: [-2.0, -1.0, 0.0, 1.0, 2.0]  # slider 1 × slider 2 grid (paper Fig. 4) and the strips
    strip_frames: [0, 15, 30, 45, 60]
    gif_fps: 20
    gif_extreme: 2.0
