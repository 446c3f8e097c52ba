"""The VAE state representation: frame datasets, model and training."""
