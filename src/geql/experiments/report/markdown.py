"""The little Markdown the reports are made of: headed sections, tables, images.

A section is a list of lines, its heading first and its blocks after it, one blank line
between blocks; a document is its sections, one blank line between them, ending in a newline.
"""

from __future__ import annotations

Block = str | list[str]


def section(title: str, *blocks: Block, level: int = 2) -> list[str]:
    """``title`` as a heading, then each block (a line, or lines kept together) after a blank."""
    lines = [f"{'#' * level} {title}"]
    for block in blocks:
        lines += ["", *([block] if isinstance(block, str) else block)]
    return lines


def table(header: list[str], align: str, rows: list[list[str]]) -> list[str]:
    """A pipe table; ``align`` has one letter per column: ``l`` (left) or ``r`` (right)."""
    rule = "|" + "".join({"l": "---|", "r": "---:|"}[a] for a in align)
    return [_row(header), rule, *(_row(cells) for cells in rows)]


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def image(alt: str, target: str) -> str:
    """An image line: ``target`` is a file beside the report."""
    return f"![{alt}]({target})"


def document(sections: list[list[str]]) -> str:
    """The sections as one text, a blank line between them and a newline at the end."""
    lines: list[str] = []
    for lines_of_section in sections:
        lines += [""] if lines else []
        lines += lines_of_section
    return "\n".join(lines) + "\n"
