"""Write the hyperparameter reference page from the registry's parameter declarations.

``python scripts/docs_reference.py`` writes docs/guide/hyperparameters.md from
:func:`geql.reference.reference_markdown` (every component's declared parameters, the paper's
value and each public preset's); ``--check`` only compares, and exits 1 if the committed page
differs. tests/test_presets_archive.py runs the same comparison, so a changed declaration or
preset fails the tests until the page is regenerated.
"""

from __future__ import annotations

import sys
from pathlib import Path

from geql.atomic import atomic_write_bytes
from geql.reference import reference_markdown

PAGE = Path(__file__).resolve().parent.parent / "docs" / "guide" / "hyperparameters.md"


def main(argv: list[str]) -> int:
    """Write the page, or with ``--check`` report whether it is current (exit 1 if not)."""
    text = reference_markdown()
    if argv[1:] == ["--check"]:
        current = PAGE.exists() and PAGE.read_text() == text
        print(f"{PAGE.name}: {'current' if current else 'stale: run scripts/docs_reference.py'}")
        return 0 if current else 1
    if argv[1:]:
        print("usage: python scripts/docs_reference.py [--check]", file=sys.stderr)
        return 2
    atomic_write_bytes(PAGE, text.encode())
    print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
