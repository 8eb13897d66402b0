# @package _global_
# The paper's method as published: the sliders are the first 3 principal components of the latent means,
# trained with a plain MSE at a constant learning rate, decoded without a low-pass (the defaults: the root-velocity
# channels weighted 10x, a foot-skate term, a warmed-up, cosine-decayed learning rate, the output low-pass, and
# decoupled, phase-free
# regression sliders with a phase dial, which the claims measured better on held-out subjects).
# `python -m walkvae.config experiment=paper && dvc repro` (with data=cmu for the CMU walking set).
analysis:
  pca:
    method: pca
    readout: inverse  # the paper's sliders as PCA gives them: projected, no phase sliders, not decoupled
    phase_free: false
    phase_dial: false
    phase_coupling: false
    decouple:
      rounds: 0
    straighten:
      rounds: 0
    calibration:
      bases: 0  # PCA components have no factor to be calibrated in
train:
  warmup_steps: 0     # the paper's constant learning rate
  lr_decay: none
  loss:
    root_weight: 1.0  # the paper's plain MSE
    foot_skate:
      weight: 0.0     # no foot term
      prior_weight: 0.0
  augment:
    mirror: false
model:
  dropout: 0.2       # the paper's (the default is 0: README, Dropout)
  output_smoothing: 0.0  # the paper's decoder ends on its last convolution
