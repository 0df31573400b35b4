"""The generated block of a task module: the values ``python -m soppi_gym.tune … write=true`` found.

Each task module (``soppi_gym/envs/defaults/<task>.py``) holds, between the lines :data:`BEGIN` and
:data:`END`, two plain literals and nothing else::

    TUNED: dict[str, dict[str, Any]] = {"mppi": {"sigma_fraction": 0.2, "temperature": 3.1}}
    TUNING: dict[str, dict[str, Any]] = {"mppi": {"budget": 30, "seeds": [100, 101], ...}}

``TUNED`` maps a planner key (:func:`~soppi_gym.envs.defaults.common.tuned_keys`: ``mppi``, ``soppi``,
``stein_mpc``, ``svg_mppi``, ``…_autograd``, ``…_noisy``) to field values that the module's
``hyperparameters()`` lays over its hand-written table; ``TUNING`` says how each entry was found (the budget:
trials, tuning seeds and episode steps; the objective and its best value; the search space; the command and
the code version). This module reads the block without running the module (:func:`read_block`, through
``ast.literal_eval``) and rewrites only the block (:func:`write_block`, atomically); the rest of the file is
kept byte for byte.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from soppi_gym.core.files import write_atomically

__all__ = ["BEGIN", "END", "BlockError", "read_block", "render_block", "replace_block", "write_block"]

BEGIN = "# BEGIN tuned by python -m soppi_gym.tune (generated: rerun it with write=true; edits here are lost)"
"""The first line of the generated block."""
END = "# END tuned"
"""The last line of the generated block."""

_NAMES = ("TUNED", "TUNING")
_WIDTH = 120  # the project's line length


class BlockError(ValueError):
    """A module without exactly one well-formed generated block."""


def _span(text: str, path: Any = None) -> tuple[int, int]:
    # the character range of the block's body (between the BEGIN line and the END line)
    lines = text.splitlines(keepends=True)
    begins = [i for i, line in enumerate(lines) if line.rstrip("\r\n") == BEGIN]
    ends = [i for i, line in enumerate(lines) if line.rstrip("\r\n") == END]
    where = f"{path}: " if path is not None else ""
    if len(begins) != 1 or len(ends) != 1 or ends[0] < begins[0]:
        raise BlockError(f"{where}expected one generated block, from the line {BEGIN!r} to the line {END!r} "
                         f"(found {len(begins)} BEGIN and {len(ends)} END lines)")
    start = sum(len(line) for line in lines[: begins[0] + 1])
    stop = sum(len(line) for line in lines[: ends[0]])
    return start, stop


def read_block(text: str, path: Any = None) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]]]:
    """``(TUNED, TUNING)`` of a module's source ``text``, read as literals (nothing is executed); a block
    that holds anything but these two assignments (and their docstrings) raises :class:`BlockError`."""
    start, stop = _span(text, path)
    where = f"{path}: " if path is not None else ""
    try:
        tree = ast.parse(text[start:stop])
    except SyntaxError as error:
        raise BlockError(f"{where}the generated block is not valid Python: {error}") from error
    found: dict[str, Any] = {}
    for node in tree.body:
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            continue  # an attribute docstring
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.target.id in _NAMES:
            try:
                found[node.target.id] = ast.literal_eval(node.value)
            except ValueError as error:
                raise BlockError(f"{where}{node.target.id} in the generated block is not a literal") from error
            continue
        raise BlockError(f"{where}the generated block may hold only TUNED and TUNING (line {node.lineno})")
    tuned, tuning = found.get("TUNED", {}), found.get("TUNING", {})
    for name, value in (("TUNED", tuned), ("TUNING", tuning)):
        if not isinstance(value, dict) or not all(isinstance(k, str) and isinstance(v, dict)
                                                  for k, v in value.items()):
            raise BlockError(f"{where}{name} must be a dict of planner key -> dict")
    return tuned, tuning


def _literal(value: Any, indent: int) -> str:
    # Python source of a literal, within the line length where it can be (dicts and lists one item a line)
    pad = " " * indent
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"cannot write the non-finite value {value!r} into a module")
    flat = repr(value)
    if len(flat) + indent <= _WIDTH - 1 or not isinstance(value, (dict, list, tuple, str)):
        return flat
    inner = " " * (indent + 4)
    if isinstance(value, str):  # split into adjacent string literals, each line within the width once escaped
        room = max(20, _WIDTH - 1 - len(inner))
        parts, current = [], ""
        for char in value:
            if current and len(repr(current + char)) > room:
                parts.append(current)
                current = ""
            current += char
        parts.append(current)
        return "(\n" + "".join(f"{inner}{part!r}\n" for part in parts) + f"{pad})"
    if isinstance(value, dict):
        items = [f"{inner}{key!r}: {_literal(item, indent + 4)},\n" for key, item in value.items()]
        return "{\n" + "".join(items) + f"{pad}}}"
    items = [f"{inner}{_literal(item, indent + 4)},\n" for item in value]
    brackets = "[]" if isinstance(value, list) else "()"
    return brackets[0] + "\n" + "".join(items) + pad + brackets[1]


def render_block(tuned: Mapping[str, Mapping[str, Any]], tuning: Mapping[str, Mapping[str, Any]]) -> str:
    """The body of the generated block (without its BEGIN and END lines) for ``TUNED`` and ``TUNING``."""
    tuned = {str(k): dict(v) for k, v in sorted(tuned.items())}
    tuning = {str(k): dict(v) for k, v in sorted(tuning.items())}
    body = (
        f"TUNED: dict[str, dict[str, Any]] = {_literal(tuned, 0)}\n"
        '"""Values found by ``python -m soppi_gym.tune … write=true``, per planner key (``mppi``, ``soppi``, ...,\n'
        "``…_autograd``, ``…_noisy``), laid over the values above; how each was found is in :data:`TUNING`.\"\"\"\n"
        "\n"
        f"TUNING: dict[str, dict[str, Any]] = {_literal(tuning, 0)}\n"
        '"""How each entry of :data:`TUNED` was found: its budget (``trials`` × the tuning ``seeds`` × '
        "``episode_steps``),\nthe objective, its best value, the search space, the command and the code version. "
        "Compare planners only\nat the same budget.\"\"\"\n"
    )
    if read_block(f"{BEGIN}\n{body}{END}\n") != (tuned, tuning):  # the literals read back as written
        raise ValueError("the tuned values do not survive a round trip through Python literals")
    return body


def replace_block(text: str, tuned: Mapping[str, Mapping[str, Any]], tuning: Mapping[str, Mapping[str, Any]],
                  path: Any = None) -> str:
    """``text`` with its generated block's body replaced by :func:`render_block` (the rest unchanged); the
    result must parse as Python."""
    start, stop = _span(text, path)
    new = text[:start] + render_block(tuned, tuning) + text[stop:]
    ast.parse(new)
    return new


def write_block(path: str | Path, key: str, values: Mapping[str, Any], metadata: Mapping[str, Any]) -> Path:
    """Set ``TUNED[key] = values`` and ``TUNING[key] = metadata`` in the module file ``path`` (other keys
    kept), rewriting only its generated block, atomically (a temporary file in the same folder, then a
    rename, keeping the file's mode)."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    tuned, tuning = read_block(text, path)
    tuned[key], tuning[key] = dict(values), dict(metadata)
    new = replace_block(text, tuned, tuning, path)
    return write_atomically(path, lambda handle: handle.write(new), mode=path.stat().st_mode & 0o777)
