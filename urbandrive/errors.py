"""The package's errors: one base, :class:`UrbandriveError`, for every problem a user can
cause or fix (a bad option, a file that is not what it should be, SUMO refusing a net).

The command-line boundary (:func:`urbandrive.cli.run_cli`) prints these as one line and
exits 2; any other exception is a bug and keeps its traceback. Each class keeps the
builtin base it had before the base existed (``ValueError``, ``RuntimeError``, ...), so an
``except ValueError`` elsewhere still catches it. Light to import: no third-party module.
"""

from __future__ import annotations


class UrbandriveError(Exception):
    """A problem with the input or the environment that the user can fix; the message
    says what and where, in one line."""


class ConfigError(UrbandriveError, ValueError):
    """A configuration key or value, a command-line option, or a combination of them is
    not valid."""


class NetworkError(UrbandriveError, ValueError):
    """The network file cannot be used for driving."""


class SimError(UrbandriveError, RuntimeError):
    """SUMO lost or refused the ego; the episode cannot go on."""


class NetBuildError(UrbandriveError, RuntimeError):
    """A SUMO command failed, or a built net is not what the build expects."""


class VAEQualityError(UrbandriveError, ValueError):
    """The trained VAE reconstructs less than ``min_recon_r2`` asks."""


class WorkerDiedError(UrbandriveError, RuntimeError):
    """A vectorised env's worker process ended in the middle of training."""


class CheckpointError(UrbandriveError, ValueError):
    """A saved model, VAE, dataset or run folder is not what it should be: not ours, from
    another setting, or incomplete."""


class RunDirError(UrbandriveError, ValueError):
    """A run or results folder cannot be used: it already holds a run, cannot be written,
    has too little free space, or has nothing to report yet."""


class ActionError(UrbandriveError, ValueError):
    """An action given to the env is not two finite numbers (a diverged policy)."""


class InputNotFoundError(UrbandriveError, FileNotFoundError):
    """A file, folder or SUMO binary the command needs does not exist."""
