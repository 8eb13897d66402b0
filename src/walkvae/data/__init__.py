"""Data loading for training (LightningDataModule over the normalised windows)."""
