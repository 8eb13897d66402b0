# @package _global_
# The paper's baseline: a plain autoencoder (β = 0, no sampling). `python -m walkvae.train experiment=ae`
defaults:
  - override /model: conv_ae

train:
  beta:
    max: 0.0
  mlflow:
    register: null   # the baseline is not the pipeline's model: walkvae@pipeline stays on the VAE
    tags:
      baseline: autoencoder
