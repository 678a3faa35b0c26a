"""MkDocs hook: show the Sphinx roles of geql's docstrings as plain code in the API reference.

geql's docstrings are numpydoc, read by Python's ``help`` and IDEs as well as by mkdocstrings,
and name other objects with Sphinx roles (``:func:`geql.load```). mkdocstrings renders a role's
target as code but leaves the role's name in front of it (":func:" then ``geql.load``); this
drops the name, and the ``~`` that asks Sphinx to show only the last part of the target.
"""

from __future__ import annotations

import re

_ROLE = re.compile(r":(?:func|meth|mod|class|attr|exc|data|obj):(<code>)(~?)")


def on_page_content(html: str, **kwargs: object) -> str:
    """The page's HTML with every role name in front of a code span removed."""
    return _ROLE.sub(r"\1", html)
