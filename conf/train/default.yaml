# Training settings for the train DVC stage and `python -m walkvae.train` (relative paths: project root).
seed: 0
num_threads: 1             # torch CPU threads (null = torch's default); 1 is fastest on a shared 2-core CPU
data:
  windows: ${paths.data}/normalize/windows.npz
  stats: ${paths.data}/normalize/stats.npz
  batch_size: 64
  num_workers: 0
  max_train_windows: null  # keep a fixed random subset of the train split (CPU-sized sweeps)
  turning_balance: 0.0     # draw train windows so that their turning-rate histogram is flattened: a window in
                           # a bin of n gets weight n^-power (0 = plain shuffling, 1 = every bin equally often)
  turning_bins: 8          # equal-width turning-rate bins for turning_balance
steps: null               # training length in optimiser steps, rounded up to whole epochs (replaces
                           # trainer.max_epochs; null = trainer.max_epochs): more data, same CPU time
warmup_steps: 200          # the learning rate ramps linearly up to optimizer.lr over this many optimiser steps
lr_decay: cosine           # then: none (constant lr) | cosine (down to 0 at the last step); lr_factor in
                           # walkvae.models.lit_vae. Without the warm-up CMU + Bandai seed 2 blew up at its
                           # 6th step; with the decay the synthetic seeds pass C2 and both data sets
                           # reconstruct below PCA-20 (README, Training); experiment=paper: 0, none
augment:
  mirror: false            # add the left-right mirror of every train window (walkvae.features.mirror)
loss:                      # total = alpha·recon(MSE) + beta·KL + tc·TC + gamma·L1(weights)
  alpha: 1.0
  gamma: 1.0e-7
  tc: 0.0                  # extra weight on the total correlation (beta-TCVAE); same scale as beta.max
  root_weight: 10.0        # weight of the root-velocity channels (vx, vz, yaw rate) in the MSE, body = 1; with 1
                           # the decoder shrinks a window's turning and the turning slider fails on both data
                           # sets (README, Sliders); experiment=paper: 1
  foot_skate:              # walkvae.models.foot_skate: + weight · mean ‖v_rec − v_real‖² (m²/s²) of the feet's
                           # velocity over the ground, on the frame steps where the real foot stands
    weight: 0.3            # 0 = off (experiment=paper). The plain MSE let synthetic reconstructions skate
                           # 2.1 x as fast as the real clips (Q: <= 1.2 x); 0.3 gave 1.2 x at no cost in MPJPE,
                           # 1.0 the same skating at 7 % more (README, Training)
    prior_weight: 0.3      # + prior_weight · mean ‖v‖² of the feet over their own stance steps in clips decoded
                           # from latents no window was encoded to (walkvae.models.foot_skate.own_stance_slide).
                           # With the guard and 16 latents: generated skating 1.24-1.30 x real (1.71-1.85 x
                           # off) and C1-C5, R in three seeds of three (README, Training). 0 = off
    prior_samples: normal  # those latents: normal = N(0, I); shuffled = the batch's posterior samples with each
                           # coordinate permuted across the batch
    prior_batch: 16        # latents decoded per step for it (0: the batch's size); 16 of 64 cost 1.14 x a
                           # plain step's CPU, 64 cost 1.50 x, and 64 lost C1 in seed 0
    prior_stance_weight: 0.1  # with prior_weight > 0: + this · |soft stance share of those clips − the real
                           # batch's|. Without it the term is met by standing (their feet in stance on 98-100 %
                           # of the steps, real 73 %) and seed 2 lost C1, C2 and C4 (README, Training)
    left_foot: ${features.joints.left_foot}     # foot joints (names), ankle then toe
    right_foot: ${features.joints.right_foot}
    contact_heights: ${analysis.evaluate.quality.contact_heights}  # per foot joint, as Q counts contact
    fps: ${features.fps}
beta:                      # walkvae.models.beta_schedule.BetaSigmoid: 0 at start, sigmoid up to max
  max: 1.0e-3              # per-element MSE scale; ≈ β 2 of a textbook β-VAE (see lit_vae.py)
  midpoint: 60             # in `unit`s
  steepness: 0.08          # per `unit`
  unit: epoch              # epoch | step
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 1.0e-3
out_dir: ${paths.models}/vae               # model directory (a multirun job writes under its job dir)
metrics_file: ${paths.reports}/train_metrics.json
ckpt_root: ${paths.models}/checkpoints     # resume state, one folder per config; removed on success
resume: true
mlflow:
  tracking_uri: null       # null: $MLFLOW_TRACKING_URI, else sqlite:///<project root>/mlflow.db
  artifact_root: null      # null: <folder of the sqlite db>/mlruns (servers use their own store)
  experiment: walkvae
  run_name: null
  log_model: true          # mlflow.pytorch.log_model with input example + signature
  register:                # the logged model as a version of this Model Registry model (null: not registered)
    name: walkvae
    alias: pipeline        # moved to each new version: walkvae app --model models:/walkvae@pipeline
  tags: {}
