"""What a process of the package shows on its console: the library's log lines
(:func:`setup_logging`) and the error boundary every entry point runs in
(:func:`error_boundary`: the CLIs through :func:`urbandrive.cli.run_cli`, and the study's
child processes, :mod:`urbandrive.study.child`)."""

from __future__ import annotations

import argparse
import json
import logging
import pickle
import sys
import zipfile
from collections.abc import Callable

import yaml

from urbandrive.errors import UrbandriveError


# -- logging --------------------------------------------------------------------------
class _ConsoleHandler(logging.Handler):
    """Progress (INFO) to ``sys.stdout``, warnings and errors to ``sys.stderr``, as the
    commands printed them; the streams are looked up per record (a test's capture too)."""

    def emit(self, record: logging.LogRecord) -> None:
        stream = sys.stderr if record.levelno >= logging.WARNING else sys.stdout
        try:
            stream.write(self.format(record) + "\n")
            stream.flush()
        except Exception:  # noqa: BLE001  (logging's convention: report, never raise)
            self.handleError(record)


def setup_logging(level: int = logging.INFO) -> None:
    """The library's messages (the ``urbandrive.*`` loggers) as plain lines, ``%(message)s``:
    progress on stdout, warnings on stderr. Set once per process; a CLI inside a CLI (or
    a second call) changes nothing."""
    logger = logging.getLogger("urbandrive")
    if any(isinstance(handler, _ConsoleHandler) for handler in logger.handlers):
        return
    handler = _ConsoleHandler()
    handler.setFormatter(logging.Formatter("%(message)s"))
    logger.addHandler(handler)
    logger.setLevel(level)
    logger.propagate = False


# -- the error boundary ---------------------------------------------------------------
# our errors, argparse's, and the OS's about a path the user gave
USER_ERRORS = (UrbandriveError, argparse.ArgumentError, argparse.ArgumentTypeError,
               FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError)
# the libraries' errors about a file that is not what it should be
INPUT_ERRORS = (zipfile.BadZipFile, yaml.YAMLError, json.JSONDecodeError, UnicodeDecodeError,
                pickle.UnpicklingError, EOFError)


def error_boundary(work: Callable[[], int]) -> int:
    """Run ``work`` with logging set up (:func:`setup_logging`); its exit code. Our errors
    (:class:`~urbandrive.errors.UrbandriveError`), argparse's, and the libraries' errors
    about bad input (a truncated zip, bad YAML, a file that is no pickle) become one line
    on stderr and exit code 2; Ctrl-C is exit 130. Anything else, a plain ``ValueError``
    too, is a bug and keeps its traceback."""
    setup_logging()
    try:
        return work()
    except USER_ERRORS as exc:
        print(f"error: {exc}", file=sys.stderr)
    except INPUT_ERRORS as exc:
        print(f"error: unreadable input ({type(exc).__name__}: {exc}); check the file, or"
              " write it again", file=sys.stderr)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 2
