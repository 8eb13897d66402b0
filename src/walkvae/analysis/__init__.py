"""Analysis of a trained model: PCA sliders, baselines, latent statistics, disentanglement, quality."""
