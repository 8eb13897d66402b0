# The paper's temporal convolutional β-VAE (walkvae.models.conv_vae.ConvVAE); keys are its arguments.
_target_: walkvae.models.conv_vae.ConvVAE
n_frames: 61          # clip length (1 s at 60 fps); the net pads to 64 internally and crops back
n_channels: 66        # 21 joints × 3 + root vx, vz, yaw rate
latent_dim: 20        # c
# One temporal width for all six convolutions. 25 = Holden et al. 2016; a deepest encoder unit sees
# 7·w + 1 frames (176), i.e. the whole clip. Sweep 9, 15, 25 (all cover the 61 frames).
filter_width: 25
channels: [32, 64, 64]   # encoder conv outputs; the decoder mirrors them (sized for a 2-core CPU)
# Dropout before every convolution. 0: with the paper's 0.2 the network reconstructs the synthetic test
# clips 12 % worse than PCA-20 and the leg sliders fail C1/C2 in 3 of 3 seeds; without it, 20 % better
# than PCA-20 and C1-C4 pass (README, Dropout). experiment=paper: 0.2.
dropout: 0.0
variational: true     # false = the plain autoencoder baseline (no sampling, β = 0): model=conv_ae
# σ (frames) of a fixed Gaussian low-pass that ends the decoder. The decoder's sub-millimetre frame-to-frame
# noise alone made the decoded clips accelerate 1.7-1.9x as much as real ones (Q: within ±30 %); σ = 1
# brings that to 1.0-1.1x at no cost in MPJPE (README, Training). experiment=paper: 0.
output_smoothing: 1.0
