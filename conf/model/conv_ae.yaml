# The paper's baseline: the same network as a plain autoencoder (z = μ, no sampling, β·KL dropped).
defaults:
  - conv_vae
  - _self_

variational: false
