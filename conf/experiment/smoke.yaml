# @package _global_
# The whole pipeline at toy size, for the end-to-end tests (tests/test_pipeline_e2e.py) and a quick look:
# `python -m walkvae.config experiment=smoke && dvc repro`. Every stage runs for real; the sizes are small.
synthetic:
  clips: 32
model:
  channels: [8, 16, 16]
trainer:
  max_epochs: 3
train:
  warmup_steps: 2    # of the 7 steps an epoch (a run of one epoch must still reach the learning rate)
  data:
    max_train_windows: 400
  beta:
    midpoint: 1
    steepness: 2.0
  mlflow:
    experiment: walkvae-smoke
    log_model: false
analysis:
  pca:
    decouple:
      rounds: 1
      bases: 10
      helpers: 2
    straighten:
      rounds: 1
      bases: 10
      helpers: 2
    calibration:
      bases: 10
  evaluate:
    max_windows: 300
    baseline:
      max_train_windows: 600
    disentanglement:
      max_points: 300
      null_permutations: 10
      dci:
        n_estimators: 10
    claims:
      base_points: 20
      bootstrap: 30
    quality:
      samples: 100
