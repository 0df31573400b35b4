"""Run records (``result.json``): written atomically, read back tolerantly.

A record is a JSON object with ``"status": "complete"``, the resolved ``config``, the ``seed``, the
agent's ``label``, per-step ``series`` and the task's ``metrics``. A run folder whose ``result.json``
is missing, unreadable or not complete is treated as not done (the sweep reruns it, the report skips it).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["RESULT_FILE", "find_results", "load_result", "to_jsonable", "write_json_atomic"]

RESULT_FILE = "result.json"
"""The name of a run's record in its output folder."""


def to_jsonable(value: Any) -> Any:
    """Numpy arrays and scalars, tuples and non-finite floats turned into plain JSON values
    (NaN and ±inf become None)."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars, 0-d tensors
        return to_jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json_atomic(path: str | Path, record: Any) -> Path:
    """Write ``record`` as JSON to ``path`` through a temporary file in the same folder and a rename,
    so a reader (or a killed sweep) never sees a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as handle:
            json.dump(to_jsonable(record), handle, allow_nan=False)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_result(path: str | Path) -> dict[str, Any]:
    """The record in ``path``; raises ``ValueError`` (with the reason) when it is unreadable or not a
    complete run record."""
    path = Path(path)
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: unreadable ({error})") from error
    if not isinstance(record, dict) or record.get("status") != "complete":
        raise ValueError(f"{path}: not a complete run record")
    for key in ("config", "label", "metrics"):
        if key not in record:
            raise ValueError(f"{path}: missing {key!r}")
    return record


def find_results(root: str | Path) -> Iterator[Path]:
    """Every ``result.json`` under ``root``, in sorted order."""
    yield from sorted(Path(root).rglob(RESULT_FILE))
