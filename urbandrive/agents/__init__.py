"""Stable-Baselines3 agents: construction, the pixel CNN, logging and run directories."""


class WorkerDiedError(RuntimeError):
    """A SubprocVecEnv worker process ended in the middle of training (light to import:
    the CLIs catch it without loading SB3)."""
