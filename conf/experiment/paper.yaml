# @package _global_
# The paper's method as published: the sliders are the first 3 principal components of the latent means
# (the default is the regression sliders, which the claims measured better on held-out subjects).
# `python -m walkvae.config experiment=paper && dvc repro` (with data=cmu for the CMU walking set).
analysis:
  pca:
    method: pca
train:
  augment:
    mirror: false
