"""Subcommands registered with the ``geql`` CLI (placeholder until this part lands)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this module's subcommands to the ``geql`` parser."""
