"""Stable-Baselines3 agents: construction, the pixel CNN, logging and run directories."""

# re-exported from here, light to import: code catches it without loading SB3
from urbandrive.errors import WorkerDiedError as WorkerDiedError
