"""Body-local features, gait proxy factors, windows and splits, normalisation (the features stages)."""
