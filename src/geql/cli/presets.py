"""``geql presets [NAME] [--all]``: the presets to choose among, and one preset's full table.

Also the ``--preset`` option's argparse type. The public presets are the choices; geql's
archived earlier defaults are never offered (not in ``--help``, not in an error's list), yet a
name spelled out still works: ``archive:geql-v1``, the explicit form, or the bare ``geql-v1``,
which earlier docs and scripts spell, with a one-line note on stderr saying it is archived.
Refusing the bare name would break every command copied from before the archive for no gain in
what it runs; the note keeps the choice deliberate.
"""

from __future__ import annotations

import argparse
import sys

from geql import presets, registry
from geql.cli.help import with_examples
from geql.errors import ConfigError
from geql.reference import format_preset_table


def preset_name(text: str) -> str:
    """An argparse type: a public preset, or an archived one spelled out (either form)."""
    try:
        presets.canonical_name(text)
    except ConfigError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def public_metavar() -> str:
    """``{geql,paper,...}``: the choices ``--help`` shows, the public presets only."""
    return "{" + ",".join(registry.names("preset")) + "}"


def public_help() -> str:
    """Each public preset with its "use it when", for the ``--preset`` option's help."""
    return "; ".join(f"{n}: {registry.get('preset', n).summary}" for n in registry.names("preset"))


def note_if_archived(command: str, name: str) -> None:
    """A one-line note on stderr when ``name`` is an archived preset given by its bare name."""
    if presets.is_archived(name) and not name.startswith(presets.ARCHIVE_PREFIX):
        summary = registry.get("preset", name).summary
        print(
            f"geql {command}: note: {name} is archived ({summary}), kept so earlier results "
            f"reproduce; --preset {presets.ARCHIVE_PREFIX}{name} says so, `geql presets` lists "
            "the ones to choose from",
            file=sys.stderr,
        )


def _presets(args: argparse.Namespace) -> int:
    if args.name is not None:
        print(format_preset_table(args.name))
        return 0
    public, archived = registry.names("preset"), registry.archived("preset")
    width = max(len(presets.ARCHIVE_PREFIX + n) for n in (*public, *archived))
    for name in public:
        default = " (default)" if name == presets.DEFAULT_PRESET else ""
        print(f"{name:<{width}}  {registry.get('preset', name).summary}{default}")
    if args.all:
        print("\narchived: geql's earlier defaults, kept so the results run with them reproduce")
        for name in archived:
            shown = presets.ARCHIVE_PREFIX + name
            print(f"{shown:<{width}}  {registry.get('preset', name).summary}")
    print(
        "\n`geql presets NAME` prints a preset's values beside the paper's"
        + ("" if args.all else "; --all lists the archived earlier defaults too")
    )
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``geql presets`` to the ``geql`` parser."""
    command = subparsers.add_parser(
        "presets",
        help="list the presets with when to use each, or print one preset's values",
        description=(
            "List the presets to choose among, each with when to use it; with NAME, print every "
            "hyperparameter that preset sets, per component, beside the paper's value."
        ),
        **with_examples(
            "geql presets                    # the presets to choose among, with when to use each",
            "geql presets geql-long-horizon  # every value one preset sets",
            "geql presets --all              # also the archived earlier defaults",
        ),
    )
    command.add_argument(
        "name",
        nargs="?",
        metavar="NAME",
        help="a preset (an archived one as archive:NAME) whose values to print",
    )
    command.add_argument(
        "--all",
        action="store_true",
        help="also list geql's archived earlier defaults (archive:geql-v1 ... archive:geql-v4)",
    )
    command.set_defaults(handler=_presets)
