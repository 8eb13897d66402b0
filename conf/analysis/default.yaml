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
  # The sliders from the latent means μ of (a random subset of) the training windows (walkvae.analysis.pca):
  # pca = the paper's PCA (n_components); pca_dephased = the same PCA after the stride phase is regressed out;
  # regression = the latent change per SD of left step, right step and turning, holding the others and the
  # stride phase fixed (in factor SDs, + 2 phase sliders); decoded = the latent change that makes the decoder's
  # output change one factor alone, from the factors measured on decoded training means (+ 2 phase sliders).
  method: regression  # the claims' best on held-out subjects (see README, Sliders); experiment=paper: pca
  n_components: 3     # pca / pca_dephased only
  # regression / decoded only (experiment=paper: inverse, false, false; README, The phase dial):
  readout: quadratic   # how a window reads as slider values: regression = its factors predicted from the latent
                       # means (in factor SDs); quadratic = the same from the means and their pairwise products
                       # (README, The quadratic readout); inverse = the least-squares coordinates of its mean
                       # in the sliders
  readout_ridge: 0.001  # quadratic only: the ridge λ per window, on the standardised latent coordinates
  phase_free: true     # each factor slider's latent step taken out of the plane of the two phase sliders
  phase_dial: true     # the two phase sliders are a dial: the claims' and quality's random settings put them on
                       # the training windows' median radius at a uniform angle, not at N(0, 1) each (set after
                       # the decoupling, whose own settings stay N(0, 1))
  phase_coupling: true # each factor slider's latent step turns with the stride phase: s_k (p @ G_k) added, G from
                       # the training means' regression on factor x phase products (README, Phase-coupled sliders)
  decoded_refit:  # decoded: fit again on decoded random slider settings (N(0,1) clipped to ±range)
    rounds: 2
    samples: 2000
    range: 2.0
  decouple:  # regression / decoded: re-mix the 3 factor sliders until, decoded, each changes its own factor alone
    rounds: 3       # measure-and-re-mix rounds (0 = off); each decodes (sliders + helpers) x bases x len(values)
    bases: 600      # random settings of the other sliders (N(0,1) clipped to ±base_range), not the evaluation's
    values: [-2.0, -1.0, 0.0, 1.0, 2.0]
    base_range: 2.0
    ridge: 0.05     # relative to the pool's mean squared effect: keeps each slider near where it started
    helpers: 8      # principal directions of the means outside the sliders' span, mixed in to cancel off-target effects
  straighten:  # regression / decoded, after the phase dial: each factor slider a curve z0 + s step + s^2 curvature,
               # re-mixed until, decoded from dial settings of the others, no other factor bends along it (README,
               # Straightened sliders); the first six keys as decouple's (0 rounds = off: straight sliders)
    rounds: 4       # sweep-and-correct rounds; each decodes 3 sliders x bases x len(values), the pool once more
    bases: 300
    values: [-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0]  # the claims' sweep
    base_range: 2.0
    ridge: 0.05
    helpers: 8
    gain: 0.5       # each round adds this share of the correction: the rounds a slider can stop at are closer
    monotone_tol_sd: ${analysis.evaluate.claims.monotone_tol_sd}
    monotone_slack: 0.02  # a round is kept only if each slider's own monotone share is >= the input's - this
  # regression / decoded: each factor slider's value in its factor's unit (left step in cm, turning in deg/s):
  # the line factor = unit_offset + effect_per_unit x value, fitted on decoded sweeps from random settings of
  # the others (the phase on its dial); the app shows the sliders in these units (README, Calibrated sliders)
  calibration:
    bases: 300      # 0 = no calibration (experiment=paper)
    values: [-2.0, -1.0, 0.0, 1.0, 2.0]
    base_range: 2.0
  split: train
  max_windows: 20000  # null = every window of the split
  out: ${analysis.model_dir}/sliders.npz

evaluate:
  splits: [test, val]  # the first one gives the top-level keys of metrics.json; the others go under <split>.*
  sources: null  # evaluate only the windows of these sources, e.g. [cmu] for held-out CMU subjects (null = all)
  metrics: ${paths.reports}/metrics.json
  claims_table: ${paths.reports}/claims.md  # the claims as a table a person reads
  plots: ${paths.reports}/plots
  ae_model_dir: null  # a plain-autoencoder model dir (baseline.ae.*, code ae_sliders, claim C6), null = none
  max_windows: 4000  # per split, random subset (null = all)
  fail_on_nan: false  # true: exit non-zero when any metric is NaN (always listed under failed_metrics)
  baseline:
    components: [5, 20]  # full-space PCA baselines (baseline.pca_full_<k>); 5 is also the code pca5
    clip_mean: scalar  # per-clip mean removed before the PCA: scalar | pose | none
    max_train_windows: 8000  # also the training windows the slider roles and DCI are fitted on
  latent:
    active_threshold: 0.01
  disentanglement:
    num_bins: 20
    binning: quantile  # MIG's bins: quantile (equal-count) | histogram (equal-width, disentanglement_lib)
    null_permutations: 50  # shuffles of the code rows for the null (95th percentile -> <score>_excess)
    # against true factors (constant per clip: the clip is the sample), bins B such that the B x B table of a
    # slider and a factor has this many clips per cell: 3 bins on the 30 clips of the synthetic test subject
    # (20 bins there measure clip identity: README, Ground-truth MIG)
    groups_per_cell: 3
    max_points: 3000
    dci:  # fitted on the training windows, scored on the evaluated (held-out) ones
      model: gbt_regressor  # gbt_regressor | gbt_classifier | lasso
      n_estimators: 50
      max_depth: 3
      num_bins: 20
      lasso_alpha: 0.01
  claims:  # ../shared/EVALUATION.md as tests (walkvae.analysis.claims)
    # random settings of the other sliders, N(0, 1) clipped to ±base_range. 500, not EVALUATION.md's minimum of
    # 100: one base moves the steps by ~1.8 SD along a slider, so at 100 the off-target mean has an SE of
    # ~0.18 SD against its 0.25 SD threshold (measured on CMU + Bandai; README, Decoupled sliders)
    base_points: 500
    base_range: 2.0
    sweep_values: [-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0]  # the swept slider, crossing zero
    monotone_tol_sd: 0.02  # a step against the trend smaller than this (factor SDs) still counts as monotone
    phase_dial: true  # the sliders' phase dial (analysis.pca.phase_dial) in the bases and quality samples;
                      # false: N(0, 1) for the phase sliders too (EVALUATION.md's letter; README, The phase dial)
    bootstrap: 200  # resamples (clips for encoding, base settings for generation) for the 95% intervals
    null_permutations: 50
    thresholds:  # the project's goals (EVALUATION.md): never loosen one to make a run pass
      change_sd: 1.0  # |change| of the target factor from -2 to +2 (paper reading: over |slider|), factor SDs
      sign_agreement: 0.95
      monotone: 0.9
      off_target_sd: 0.25  # turning slider: mean |change| of each step length, factor SDs
      turning_rho: 0.7  # |Spearman| of the turning slider with turning on held-out windows
      leg_ratio: 3.0  # |change of own leg| / |change of the other leg|
      lead_flip: 0.9  # paper reading: flipping the sign changes the leading foot
      partial_rho_own: 0.5  # partial Spearman of a step slider with its leg, controlling for the other
      partial_rho_other: 0.2  # ... and with the other leg, controlling for its own
      identifiable_r: 0.5  # |r(left, right)| at or above this: C1 / C2 are not identifiable on the set
      cv: 0.5  # C4: coefficient of variation of the target's change over base settings
      vae_over_ae_mpjpe: 1.5  # C6
      recon_r: 0.8  # R: factor on reconstructions vs originals
      recon_sd_ratio: [0.8, 1.25]
      skating_over_real: 1.2  # Q
      bone_std_cm: 0.5
      acceleration_rel: 0.3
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
