"""Helpers for tests that build documents (scenario specs) with one field changed."""

from __future__ import annotations

import copy


def with_field(base: dict, path: tuple, value) -> dict:
    """A deep copy of ``base`` with ``path`` (a tuple of keys) set to ``value``."""
    d = copy.deepcopy(base)
    node = d
    for k in path[:-1]:
        node = node.setdefault(k, {})
    node[path[-1]] = value
    return d
