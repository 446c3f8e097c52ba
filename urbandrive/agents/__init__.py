"""Stable-Baselines3 agents: construction, the pixel CNN, logging and run directories."""
