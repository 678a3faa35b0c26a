"""The ``geql`` command line: ``geql train | run | tune | report | reproduce | list | ...``.

Each group of subcommands is a module of this package (``train``: train and evaluate;
``experiments``: run, report, reproduce, list; ``voxel``: render and play) that registers itself
through a ``register(subparsers)`` function; this module only dispatches, and is the one error
boundary: user errors become a one-line message with exit code 2. The CLI is the only layer
that prints and exits; the library below it raises.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import NoReturn

from geql import __version__
from geql.cli import experiments as experiment_cli
from geql.cli import presets as preset_cli  # geql presets
from geql.cli import train as agent_cli
from geql.cli import tune as tune_cli
from geql.cli import voxel as voxel_cli
from geql.cli.help import with_examples
from geql.errors import GeqlError


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors as one ``geql: error:`` line (exit 2) instead of usage + error."""

    def error(self, message: str) -> NoReturn:
        """Print the one-line error and exit with code 2."""
        command = self.prog.removeprefix("geql").strip()
        where = f" {command}" if command else ""
        self.exit(2, f"geql{where}: error: {message} (see --help)\n")


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so a run ends as after Ctrl-C: cleanly.

    A ``BaseException`` like ``KeyboardInterrupt``, so no ``except Exception`` on the way up
    swallows it. Without it, SIGTERM's default action ends the process on the spot: no
    ``finally`` runs, worker processes are left to notice on their own, and multiprocessing's
    resource tracker warns about the semaphores it leaked.
    """


# 128 + the signal's number, as a shell reports a process the signal ended.
TERMINATED_EXIT = 128 + signal.SIGTERM


@contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While the block runs, the first SIGTERM raises :class:`Terminated`; a second one kills."""

    def handle(signum: int, frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a second SIGTERM is not to be ignored
        raise Terminated

    try:
        previous = signal.signal(signal.SIGTERM, handle)
    except ValueError:  # not the main thread (main() called from a library thread)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def build_parser() -> argparse.ArgumentParser:
    """The ``geql`` parser with every subcommand registered."""
    parser = OneLineParser(
        prog="geql",
        description="Exploratory gradient boosting for reinforcement learning (GEQL). "
        "`geql COMMAND --help` gives each command's options and examples.",
        **with_examples(
            "geql train blackjack --eval 1000 --save blackjack.npz   # train, evaluate, save",
            "geql evaluate blackjack.npz                             # a saved agent's policy",
            "geql list                                               # the experiment specs",
            "geql reproduce                                          # every figure, quick scale",
        ),
    )
    parser.add_argument("--version", action="version", version=f"geql {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    agent_cli.register(subparsers)
    experiment_cli.register(subparsers)
    preset_cli.register(subparsers)
    tune_cli.register(subparsers)
    voxel_cli.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``geql`` with ``argv``; return the exit code (2 for every user error)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # --help, --version, or an argument error already printed
        return int(stop.code or 0) if not isinstance(stop.code, str) else 2
    if not getattr(args, "handler", None):
        parser.print_help()
        return 2
    try:
        with _sigterm_raises():
            return int(args.handler(args) or 0)
    except GeqlError as error:
        return _error(str(error))
    except BrokenPipeError:
        # The reader went away (`geql list | head -1`): stop quietly, as Unix tools do.
        _silence_stdout()
        return 1
    except OSError as error:  # PermissionError, IsADirectoryError, a full disk, ...
        return _error(os_error_message(error))
    except KeyboardInterrupt:
        print("geql: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("geql: terminated", file=sys.stderr)
        return TERMINATED_EXIT


def os_error_message(error: OSError) -> str:
    """One line for an operating-system error: what failed and on which path."""
    reason = error.strerror or str(error) or type(error).__name__
    where = error.filename if error.filename is not None else ""
    if error.filename2 is not None:
        where = f"{where} -> {error.filename2}"
    return f"{reason}: {where}" if where else reason


def _error(message: str) -> int:
    first = message.strip().splitlines()[0] if message.strip() else "unknown error"
    print(f"geql: error: {first}", file=sys.stderr)
    return 2


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush cannot raise again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
