# Several GPUs on one node with Lightning DDP (one process per GPU; the batch size is per process).
# Multi-node: set num_nodes and launch through SLURM (srun) or torchrun; Lightning reads the environment.
defaults:
  - cpu
  - _self_

accelerator: gpu
devices: 2
num_nodes: 1
strategy: ddp
sync_batchnorm: false
use_distributed_sampler: true   # wraps the epoch-seeded sampler in a DistributedSampler
