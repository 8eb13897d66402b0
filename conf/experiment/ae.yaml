# @package _global_
# The paper's baseline: a plain autoencoder (β = 0, no sampling). `python -m walkvae.train experiment=ae`
defaults:
  - override /model: conv_ae

train:
  # beside the pipeline's model, not over it: models/vae and reports/train_metrics.json are the train stage's
  out_dir: ${paths.models}/ae
  metrics_file: ${paths.models}/ae/train_metrics.json
  beta:
    max: 0.0
  loss:
    foot_skate:
      prior_weight: 0.0  # an autoencoder has no prior to sample latents from
  mlflow:
    register: null   # the baseline is not the pipeline's model: walkvae@pipeline stays on the VAE
    tags:
      baseline: autoencoder
