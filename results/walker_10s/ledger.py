"""The walker at 10-s episodes: the ledger of finished runs, ``finished_runs.jsonl``, committed so the sweep spans
sessions.

The run records (``result.json`` under ``$RUNS``, default ``results/walker_10s/runs``) are git-ignored: with their
per-step series they are ~0.75 MB each, and they do not outlive the machine that made them (a fresh checkout starts
with none). The sweep needs ~32 CPU-hours, several sessions' worth, so this page keeps one line per finished run
in ``finished_runs.jsonl``: the env, row label, seed, metrics, code version, the run's identity (what decides its
result: :func:`soppi_gym.experiments.identity.run_identity`) and a hash of its resolved planner config (less
the seed). That is
what ``summary.md``'s paired tables need, and ``run.sh sweep`` skips a run the ledger holds only when the run it
would start has the same identity *and* the same resolved planner config (the values the task's Python defaults
fill in, which the identity does not see): the app's own rule for a record in a run's folder, so the ledger
resumes across commits of one ``soppi_gym`` version exactly as the app does.

Nothing stale is reused silently. ``update`` reads every record through the schema check (a damaged or
incomplete record, or one without an identity, is left out, named on stderr) and refuses, naming the run and
changing nothing, when:

- a record of a run the ledger holds (same env, label and seed) has another identity or planner config, or the
  same ones and other metrics (the code's arithmetic changed: the run no longer reproduces, so the ledger's rows
  are stale);
- one row (env and label) would hold runs of other settings (identity less the seed, or planner config).

Subcommands (``run.sh`` calls both)::

    .venv/bin/python results/walker_10s/ledger.py update              # add the finished records under $RUNS
    .venv/bin/python results/walker_10s/ledger.py has OVERRIDE...     # exit 0: the ledger holds this app run

``has`` takes the app's command-line overrides (``hydra.*`` ones are ignored), composes the app's config from
them and builds the env and agent (a few seconds) to compute the identity and planner config; exit status 1
means "not held: run it", 2 any failure (the ledger unreadable, a bad override). Updates take a lock beside the
ledger (``.finished_runs.jsonl.lock``, git-ignored), and the ledger is written atomically.
"""

from __future__ import annotations

import argparse
import fcntl
import hashlib
import json
import os
import sys
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_module

from soppi_gym.experiments.app import run_fingerprint  # (importing the app registers its resolvers and env ids)
from soppi_gym.experiments.identity import identity_hash, tag_nonfinite
from soppi_gym.experiments.results import RecordError, find_results, load_result, to_jsonable

ROOT = Path(__file__).resolve().parents[2]
LEDGER = Path(os.environ.get("LEDGER", ROOT / "results" / "walker_10s" / "finished_runs.jsonl"))
"""The committed ledger (``$LEDGER`` overrides it, for tests)."""
RUNS = Path(os.environ.get("RUNS", ROOT / "results" / "walker_10s" / "runs"))
"""The run records' folder (``run.sh``'s ``$RUNS``)."""


class LedgerError(ValueError):
    """A record that contradicts the ledger (another identity, other metrics, another planner config)."""


Key = tuple[str, str, int]  # (env name, row label, seed)


def entry_key(entry: Mapping[str, Any]) -> Key:
    """A ledger entry's (env name, row label, seed)."""
    return str(entry["env"]), str(entry["label"]), int(entry["seed"])


def digest(value: Any) -> str:
    """A short, stable hash (12 hex digits) of a JSON value, its keys sorted."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def entry_from_record(record: Mapping[str, Any], source: str) -> dict[str, Any]:
    """The ledger's line for one checked, complete record (``source``: where it was read, for messages)."""
    identity = record.get("identity")
    if not isinstance(identity, dict):
        raise LedgerError(f"{source}: the record has no identity (made before records carried one); rerun it")
    return {
        "env": record.get("env") or record["config"]["env"].get("name"),
        "label": record["label"],
        "seed": int(record["seed"]),
        "agent": record["agent"],
        "metrics": record["metrics"],
        "identity": identity,
        "identity_hash": record.get("identity_hash") or identity_hash(identity),
        "planner_config_hash": digest(_without_seed(record.get("planner_config"))),
        "code": record.get("code") or {},
        "wall_seconds": record.get("wall_seconds"),
    }


def _without_seed(planner_config: Any) -> Any:
    # a row's runs share every hyperparameter but the seed (each run's generator seed)
    if isinstance(planner_config, dict):
        return {k: v for k, v in planner_config.items() if k != "seed"}
    return planner_config


def read_ledger(path: Path = LEDGER) -> dict[Key, dict[str, Any]]:
    """The ledger's entries by key (empty when the file does not exist yet)."""
    if not path.exists():
        return {}
    entries: dict[Key, dict[str, Any]] = {}
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
            key = entry_key(entry)
        except (ValueError, KeyError, TypeError) as error:
            raise LedgerError(f"{path}:{number}: not a ledger entry ({error})") from error
        if key in entries:
            raise LedgerError(f"{path}:{number}: a second entry for {key}")
        entries[key] = entry
    return entries


def write_ledger(entries: Mapping[Key, Mapping[str, Any]], path: Path = LEDGER) -> None:
    """Write the ledger atomically (a temporary file and a rename), one line per run, sorted by key."""
    lines = [json.dumps(entries[key], sort_keys=True, separators=(",", ":")) for key in sorted(entries)]
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(temporary, "w") as handle:
        handle.write("".join(f"{line}\n" for line in lines))
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)


def _differences(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def row_settings(entry: Mapping[str, Any]) -> dict[str, Any]:
    """What every run of one row shares: the entry's identity less its seeds (the run's and the agent's) and
    its planner config hash (the planner config is hashed less its seed already)."""
    identity = {k: v for k, v in entry["identity"].items() if k != "seed"}
    if isinstance(identity.get("agent"), dict):
        identity["agent"] = {k: v for k, v in identity["agent"].items() if k != "seed"}
    return {"identity": identity, "planner_config_hash": entry["planner_config_hash"]}


def merge(entries: dict[Key, dict[str, Any]], new: Iterable[dict[str, Any]]) -> int:
    """Add ``new`` entries to ``entries`` in place, checking each against what is there; the number added.

    Raises:
        LedgerError: a new entry has the key of a held one and another identity, planner config or metrics, or
            its row (env and label) holds runs of other settings (:func:`row_settings`: e.g. other episode
            steps or a planner config the task's Python defaults changed).
    """
    added = 0
    for entry in new:
        key = entry_key(entry)
        held = entries.get(key)
        if held is not None:
            if held["identity_hash"] != entry["identity_hash"]:
                changed = _differences(held["identity"], entry["identity"])
                raise LedgerError(
                    f"{key}: the ledger holds a run of identity {held['identity_hash']}, the record is "
                    f"{entry['identity_hash']} (they differ in {changed}); the ledger keeps one run per row and "
                    f"seed: to replace it, delete its line from {LEDGER.name} and move the other identity's run "
                    f"folder out of $RUNS (the app keeps a record of other settings and writes the new run beside "
                    f"it, in <folder>_1: both would be read again)")
            if held["planner_config_hash"] != entry["planner_config_hash"]:
                raise LedgerError(
                    f"{key}: the ledger holds a run of planner config {held['planner_config_hash']}, the record "
                    f"{entry['planner_config_hash']} (the same identity: a value the task's Python defaults fill "
                    f"in changed); delete the row's lines from {LEDGER.name} and rerun it")
            if _without_timing(held) != _without_timing(entry):
                raise LedgerError(
                    f"{key}: the record reran the ledger's run (identity {entry['identity_hash']}) with other "
                    f"metrics: the ledger has {_without_timing(held)}, the record {_without_timing(entry)}; the code's "
                    f"arithmetic changed, so every ledger entry of this page is stale: rerun them all")
            continue
        settings = row_settings(entry)
        for other in entries.values():
            if other["env"] == entry["env"] and other["label"] == entry["label"]:
                theirs = row_settings(other)
                if theirs != settings:
                    changed = _differences(theirs["identity"], settings["identity"])
                    if theirs["planner_config_hash"] != settings["planner_config_hash"]:
                        changed.append("planner config")
                    raise LedgerError(
                        f"{key}: its settings are not those of the row's other runs (e.g. {entry_key(other)}; they "
                        f"differ in {changed}): a row holds one config")
        entries[key] = entry
        added += 1
    return added


def _without_timing(entry: Mapping[str, Any]) -> dict[str, Any]:
    # the metrics that decide a comparison: ms_per_step is wall-clock, never reproduced to the bit
    return {k: v for k, v in entry["metrics"].items() if k != "ms_per_step"}


def finished_entries(runs: Path) -> Iterator[dict[str, Any]]:
    """The ledger entries of the complete, schema-checked records under ``runs`` (others are named on stderr)."""
    for path in find_results(runs):
        try:
            record = load_result(path)
        except RecordError as error:
            print(f"left out: {error}", file=sys.stderr)
            continue
        if not isinstance(record.get("identity"), dict):
            print(f"left out: {path}: the record has no identity (made before records carried one)", file=sys.stderr)
            continue
        yield entry_from_record(record, str(path))


@contextmanager
def locked(path: Path) -> Iterator[None]:
    """Hold an exclusive lock (``.<ledger name>.lock`` beside the ledger at ``path``, git-ignored) while the ledger
    is read, merged and written: two sweeps on two cores update it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(f".{path.name}.lock"), "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def update(runs: Path = RUNS, path: Path = LEDGER) -> int:
    """Merge the finished records under ``runs`` into the ledger at ``path``; the number of runs added."""
    with locked(path):
        entries = read_ledger(path)
        added = merge(entries, finished_entries(runs))
        if added:
            write_ledger(entries, path)
    return added


def fingerprint_of(overrides: list[str]) -> tuple[str, str]:
    """``(identity hash, planner config hash)`` of the app run these command-line overrides start (``hydra.*``
    overrides ignored): :func:`soppi_gym.experiments.app.run_fingerprint`, hashed as :func:`entry_from_record`
    hashes a record (builds the env and agent: a few seconds)."""
    app_overrides = [o for o in overrides if not o.lstrip("+~").startswith("hydra.")]
    with initialize_config_module("soppi_gym.hydra_configs", version_base="1.3"):
        config = compose("config", overrides=app_overrides)
    identity, planner_config = run_fingerprint(config)
    as_stored = to_jsonable(tag_nonfinite(planner_config))  # as the record stores it (write_result)
    return identity_hash(identity), digest(_without_seed(as_stored))


def holds(overrides: list[str], path: Path = LEDGER) -> bool:
    """Whether the ledger holds the run these overrides start: an entry of the same identity *and* the same
    resolved planner config (the app's own rule before it skips a run: the identity alone misses the values the
    task's Python defaults fill in)."""
    wanted = fingerprint_of(overrides)
    return any((entry["identity_hash"], entry["planner_config_hash"]) == wanted for entry in read_ledger(path).values())


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring); the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("update", help="add the finished records under $RUNS to the ledger")
    has = commands.add_parser("has", help="exit 0 when the ledger holds the run these app overrides start")
    has.add_argument("overrides", nargs="+", help="the app's command-line overrides (env=..., seed=..., agent=...)")
    args = parser.parse_args(argv)
    try:
        if args.command == "update":
            added = update(RUNS, LEDGER)
            print(f"{LEDGER.name}: {added} run(s) added, {len(read_ledger(LEDGER))} held")
            return 0
        held = holds(args.overrides, LEDGER)
        print(f"{LEDGER.name} {'holds' if held else 'does not hold'}: {' '.join(args.overrides)}")
        return 0 if held else 1
    except Exception as error:  # exit 1 means "not held: run it": no failure may read so
        print(f"error: {type(error).__name__}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
