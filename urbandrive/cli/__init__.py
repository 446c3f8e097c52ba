"""Command-line entry points behind ``train.py``, ``evaluate.py`` and ``urbandrive``.

Every CLI is dispatched one way (:func:`dispatch`): the first word names a subcommand
from a table, and the rest of the command line goes to that subcommand's ``main(argv)``,
which parses it with its own parser. Every entry point passes through one error
boundary (:func:`run_cli`). Numeric options are checked where they are parsed, by the
argparse types here.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable
from dataclasses import dataclass

from urbandrive.config import TRAFFIC_LEVELS, traffic_level
from urbandrive.console import error_boundary, setup_logging  # noqa: F401  (re-exported)
from urbandrive.errors import ConfigError

Main = Callable[[list[str]], int]


@dataclass(frozen=True)
class Subcommand:
    """One subcommand: its help line and its ``main(argv)``, given as a function or as
    ``"module:function"`` (imported only when that subcommand runs)."""

    help: str
    target: Main | str

    def main(self) -> Main:
        if callable(self.target):
            return self.target
        module, _, name = self.target.partition(":")
        return getattr(importlib.import_module(module), name)


def dispatch(prog: str, commands: dict[str, Subcommand], argv: list[str] | None,
             default: str | None = None, description: str = "",
             default_takes_words: bool = False) -> int:
    """Run the subcommand that ``argv[0]`` names with the rest of ``argv``; with no name
    (or an option first), run ``default`` with all of ``argv``. ``-h`` lists them. A
    first word that names no command is refused unless ``default_takes_words`` (the
    default subcommand's positional arguments, such as evaluate.py's run folders)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in commands:
        return commands[argv[0]].main()(argv[1:])
    if argv[:1] in (["-h"], ["--help"]):
        print(usage(prog, commands, default, description))
        return 0
    unknown_word = bool(argv) and not argv[0].startswith("-") and not default_takes_words
    if default is None or unknown_word:
        named = f" '{argv[0]}'" if argv else ""
        raise ConfigError(f"{prog}: unknown command{named}; choose one of"
                          f" {', '.join(commands)} ({prog} -h lists them)")
    return commands[default].main()(argv)


def usage(prog: str, commands: dict[str, Subcommand], default: str | None,
          description: str) -> str:
    width = max(map(len, commands)) + 2
    lines = [description.strip(), "", f"usage: {prog} COMMAND [options]   ({prog} COMMAND -h"
             " for a command's options)", "", "commands:"]
    for name, command in commands.items():
        mark = " (default)" if name == default else ""
        lines.append(f"  {name.ljust(width)}{command.help}{mark}")
    return "\n".join(lines).strip() + "\n"


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error (the option and what it expects) and exit code 2."""

    def error(self, message: str):
        self.exit(2, f"error: {self.prog}: {message} ({self.prog} -h lists the options)\n")


# -- argparse types: numbers are checked where they are parsed -------------------------
def _number(kind: type, low: float | None, high: float | None, what: str):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value != value or (low is not None and value < low) or \
                (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value
    parse.__name__ = what  # argparse names the type in its messages
    return parse


positive_int = _number(int, 1, None, "a whole number >= 1")
non_negative_int = _number(int, 0, None, "a whole number >= 0")
any_int = _number(int, None, None, "a whole number")
positive_float = _number(float, 1e-12, float("inf"), "a number > 0")
non_negative_float = _number(float, 0.0, float("inf"), "a number >= 0")
fraction = _number(float, 0.0, 1.0, "a number in [0, 1]")
unit_fraction = _number(float, 1e-12, 1.0, "a number in (0, 1]")
open_fraction = _number(float, 1e-12, 1.0 - 1e-12, "a number in (0, 1)")


def traffic_arg(text: str) -> int | str | dict:
    """argparse type of ``--traffic``: a whole number of vehicles, "auto" (the town's
    default density), or a NoCrash-style level (empty, regular, dense) as its config
    section."""
    if text == "auto":
        return text
    if text in TRAFFIC_LEVELS:
        return traffic_level(text)
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(
            f"expected a number of vehicles >= 0, 'auto' or a traffic level"
            f" ({', '.join(TRAFFIC_LEVELS)}), got {text!r}")
    return value


def run_cli(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """Run ``main`` inside the package's error boundary
    (:func:`urbandrive.console.error_boundary`): our errors and bad input are one line and
    exit code 2, Ctrl-C is 130, a bug keeps its traceback."""
    return error_boundary(lambda: main(argv))
