# @package _global_
# CPU-sized sweep: `python -m walkvae.train -m experiment=sweep model.latent_dim=3,10,20
# model.filter_width=9,15,25` runs 9 trainings (each its own MLflow run in experiment walkvae-sweep).
# Fewer epochs, a train subset and a faster β ramp keep 9 runs under ~30 min on 2 CPU cores.
trainer:
  max_epochs: 20
train:
  data:
    max_train_windows: 3000
    batch_size: 128
  beta:
    midpoint: 8
    steepness: 0.5
  mlflow:
    experiment: walkvae-sweep
    log_model: false
