# lightning.Trainer on this machine's CPU. Callbacks, checkpointing and MLflow logging are added in code.
_target_: lightning.Trainer
accelerator: cpu
devices: 1
max_epochs: 200          # the paper's 200 epochs
precision: 32-true
check_val_every_n_epoch: 1
num_sanity_val_steps: 0
log_every_n_steps: 50
# progress (not set here): a bar on a terminal, else one line per epoch (walkvae.models.progress)
enable_model_summary: false
deterministic: true      # torch.use_deterministic_algorithms (+ cuDNN/cuBLAS settings on GPU): see README, Reproducibility
gradient_clip_val: null
