"""Helpers the task modules share: what a config will hold, and keeping only a config's fields."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

__all__ = ["only_fields", "resolved"]


def resolved(config_class: type, given: Mapping[str, Any], name: str) -> Any:
    """The value the field ``name`` of a ``config_class`` built from ``given`` will hold: the user's keyword,
    else the field's default (None when the class has no such field)."""
    if name in given:
        return given[name]
    for f in dataclasses.fields(config_class):
        if f.name == name:
            return f.default if f.default is not dataclasses.MISSING else None
    return None


def only_fields(config_class: type, values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` restricted to the fields of ``config_class`` (a task's table may name fields of other planners)."""
    names = {f.name for f in dataclasses.fields(config_class)}
    return {k: v for k, v in values.items() if k in names}
