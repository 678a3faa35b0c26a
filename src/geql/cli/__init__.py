"""The ``geql`` command line: ``geql train | run | report | reproduce | list | render | play``.

Each group of subcommands is a module of this package (``train``: train and evaluate;
``experiments``: run, report, reproduce, list; ``voxel``: render and play) that registers itself
through a ``register(subparsers)`` function; this module only dispatches, and is the one error
boundary: user errors become a one-line message with exit code 2. The CLI is the only layer
that prints and exits; the library below it raises.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from geql.errors import GeqlError


def build_parser() -> argparse.ArgumentParser:
    from geql import __version__
    from geql.cli import experiments as experiment_cli
    from geql.cli import train as agent_cli
    from geql.cli import voxel as voxel_cli

    parser = argparse.ArgumentParser(
        prog="geql",
        description="Exploratory gradient boosting for reinforcement learning (GEQL).",
    )
    parser.add_argument("--version", action="version", version=f"geql {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    agent_cli.register(subparsers)
    experiment_cli.register(subparsers)
    voxel_cli.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help()
        return 2
    try:
        return int(args.handler(args) or 0)
    except GeqlError as error:
        print(f"geql: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("geql: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
