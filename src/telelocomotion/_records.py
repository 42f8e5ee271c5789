"""Parameter records as plain JSON types, for logs and metadata."""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import Any

__all__ = ["to_plain"]


def to_plain(obj: Any) -> Any:
    """A dataclass (possibly nested), tuple, list or enum as plain JSON types."""
    if is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_plain(v) for v in obj]
    if hasattr(obj, "name") and hasattr(obj, "value"):  # enums
        return obj.name
    return obj
