"""Suite-wide collection order: the slow tests first.

pytest-xdist hands tests to its workers in collection order, one at a time as each finishes;
a long test collected last keeps one worker busy while the other has nothing left to run.
Started first, the long tests overlap each other and the short ones fill in around them. The
order changes nothing else: every test is independent of the others.
"""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable: slow first
