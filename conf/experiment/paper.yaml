# @package _global_
# The paper's method as published: the sliders are the first 3 principal components of the latent means,
# trained with a plain MSE (the defaults: the root-velocity channels weighted 10x, and decoupled regression
# sliders, which the claims measured better on held-out subjects).
# `python -m walkvae.config experiment=paper && dvc repro` (with data=cmu for the CMU walking set).
analysis:
  pca:
    method: pca
    decouple:
      rounds: 0  # the paper's sliders as PCA gives them
train:
  loss:
    root_weight: 1.0  # the paper's plain MSE
  augment:
    mirror: false
