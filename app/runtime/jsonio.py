"""The one JSON writer: strict JSON (no NaN or Infinity), plain lists, written atomically.

Every record the application leaves on disk goes through `write_json`, so a reader never meets
a half-written file (the payload goes to a temporary beside it, then replaces it) nor a
non-standard `NaN` token: non-finite floats become `null`, and the writer says how many.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def strict(obj: object) -> tuple[Any, int]:
    """`obj` as plain JSON values (arrays → lists, non-finite floats → None) and how many were not finite."""
    count = 0

    def walk(o: object) -> Any:
        nonlocal count
        if isinstance(o, np.ndarray):
            return walk(o.tolist())
        if isinstance(o, np.generic):
            return walk(o.item())
        if isinstance(o, float):
            if math.isfinite(o):
                return o
            count += 1
            return None
        if isinstance(o, Mapping):
            return {str(k): walk(v) for k, v in o.items()}
        if isinstance(o, list | tuple):
            return [walk(v) for v in o]
        if o is None or isinstance(o, str | int | bool):
            return o
        if isinstance(o, Path):
            return str(o)
        raise TypeError(f"cannot write {type(o).__name__} to JSON")

    return walk(obj), count


def dumps(obj: object, indent: int | None = None) -> str:
    """Strict JSON text of `obj` (see `strict`)."""
    return json.dumps(strict(obj)[0], indent=indent, allow_nan=False)


def write_json(path: Path, payload: object, indent: int | None = None) -> int:
    """Write `payload` atomically as strict JSON; returns the number of non-finite values nulled."""
    value, count = strict(payload)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(value, indent=indent, allow_nan=False))
    tmp.replace(path)  # an interrupted run never leaves half a file
    return count
