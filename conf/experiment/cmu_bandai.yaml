# @package _global_
# The paper experiment on more data: CMU + Bandai (24,100 windows), tested on held-out CMU subjects.
# `python -m walkvae.config experiment=cmu_bandai && dvc repro`. Training is counted in optimiser steps,
# so 9x the data does not mean 9x the CPU time: 4,000 steps of 64 windows (as many as 200 epochs of the
# CMU set alone), the beta ramp in steps (midpoint at 30% of the steps, as 60 of 200 epochs by default).
# Every train window is also mirrored left <-> right. The root-velocity channels (the yaw rate: how much the
# walk turns) weigh 10x in the MSE, as by default: with weight 1 the decoder shrank a reconstruction's turning
# to a third and no slider could reach |rho(s3, turning)| 0.7 on held-out CMU subjects (README, Sliders).
# On one GPU (trainer=gpu) the same steps take minutes; raise train.steps there rather than the batch size,
# which changes the noise of the optimiser.
defaults:
  - override /data: cmu_bandai

train:
  steps: 4000
  augment:
    mirror: true
  beta:
    unit: step
    midpoint: 1200
    steepness: 0.004
  loss:
    foot_skate:
      # off here: on seed 0 the term did not lower the generated clips' skating (1.41 x real against 1.37
      # without), cost 6 % in MPJPE (4.09 cm, above PCA-20's 4.08) and failed C4 (right slider: sign
      # agreement 0.94). The mocap's own stance feet move at 53 cm/s, which the term asks the decoder to
      # copy (README, Training: foot-skate term)
      weight: 0.0
      prior_weight: 0.0  # its prior-sample term is untested on this data: off with the posterior one
  mlflow:
    experiment: walkvae-cmu-bandai
    register:
      name: walkvae-cmu-bandai
      alias: pipeline
trainer:
  # the gradient's norm clipped at 1: seed 2 blew up at its 6th optimiser step (a posterior log-variance of
  # 29.5, the batch's loss 1.9e7) and the Adam second moments that one gradient inflated kept its steps small
  # for the rest of the run (README, Training: gradient clipping)
  gradient_clip_val: 1.0
analysis:
  evaluate:
    sources: [cmu]
    claims:
      # the decoupled sliders' effects vary more from one setting of the others to the next here (a step
      # length by ~1.8 SD along the turning sweep): at 500 bases the off-target mean's SE is 0.06-0.09 SD,
      # a third of its 0.25 SD threshold; 1,600 bring it to 0.04-0.05 (README, Decoupled sliders)
      base_points: 1600
