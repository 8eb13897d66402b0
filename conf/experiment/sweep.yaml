# @package _global_
# CPU-sized sweep: `python -m walkvae.train -m experiment=sweep model.latent_dim=3,10,20
# model.filter_width=9,15,25` runs 9 trainings (each its own MLflow run in experiment walkvae-sweep).
# 15 epochs on at most 1500 train windows, a faster β ramp, one torch thread per job (a shared 2-core
# machine: 2 threads under contention run several times slower than 1), no logged model: 9 runs take
# about 10-15 minutes here. With hydra/launcher=parallel two jobs run at once.
trainer:
  max_epochs: 15
train:
  num_threads: 1
  data:
    max_train_windows: 1500
    batch_size: 128
  beta:
    midpoint: 6
    steepness: 0.6
  mlflow:
    experiment: walkvae-sweep
    log_model: false
