# One GPU (install a CUDA build of torch yourself; the project pins the CPU build).
defaults:
  - cpu
  - _self_

accelerator: gpu
devices: 1
precision: 32-true     # 16-mixed / bf16-mixed also work on recent GPUs
