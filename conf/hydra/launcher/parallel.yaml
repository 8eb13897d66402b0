# Run multirun jobs in parallel processes on this machine (hydra-joblib-launcher):
#   python -m walkvae.train -m hydra/launcher=parallel hydra.launcher.n_jobs=2 model.latent_dim=3,10,20
# Set train.num_threads so n_jobs × threads ≤ cores. For a SLURM cluster use hydra-submitit-launcher
# (hydra/launcher=submitit_slurm, see README).
defaults:
  - joblib
  - _self_

n_jobs: 2
backend: loky
prefer: processes
verbose: 0
