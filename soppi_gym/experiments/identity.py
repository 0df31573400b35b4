"""What identifies a run, where its record goes, and which code made it.

A run is identified by everything that decides its result (:func:`run_identity`): the resolved ``agent``
and ``env`` configs, the ``seed``, ``episode_steps``, the installed ``soppi_gym`` version and the content hashes
of the files the agent reads (those the config names, and those the built agent loaded from its task's
defaults, which only the app knows). The app
(:func:`soppi_gym.experiments.app.run_experiment`) skips a run only when the folder's record has the same
identity *and* the same resolved planner config; a folder holding a record of other settings is never
reused: the run goes to the first free folder ``<folder>_1``, ``<folder>_2``, ... (rl-zoo's suffixes) or to
the one among them that holds its record (:func:`select_run_dir`).

Hydra's run and sweep folders are chosen the same way before Hydra writes anything into them, through
the resolvers ``${soppi_run_dir:...}`` and ``${soppi_sweep_subdir:...}`` of the app's ``config.yaml``, so a
folder's ``.hydra/config.yaml`` always describes its ``result.json``.

Code version policy: a record made by another ``soppi_gym`` version is rerun; the git commit (recorded
only when the package itself runs from a git checkout of this project) is provenance, listed by the
report, and does not force a rerun, so a long sweep resumes across commits of one version.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import subprocess
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

import soppi_gym
from soppi_gym.agents.sb3_files import POLICY_FILE, STATISTICS_FILE, WEIGHTS_FILE, is_safe_export, vecnormalize_path
from soppi_gym.experiments.overrides import job_folder_name, merge_agent_options
from soppi_gym.experiments.results import RESULT_FILE, RecordError, load_record, to_jsonable

__all__ = [
    "IDENTITY_KEYS",
    "code_version",
    "content_digest",
    "file_digests",
    "files_read",
    "identity_hash",
    "record_matches",
    "run_identity",
    "select_run_dir",
    "tag_nonfinite",
]

log = logging.getLogger(__name__)

IDENTITY_KEYS = ("agent", "env", "seed", "episode_steps")
"""The top-level app config keys that decide a run's result (with the package version)."""

DISTRIBUTION = "soppi-gym"
"""The name of this package's distribution (``pip install soppi-gym``)."""

_MAX_SUFFIX = 1000  # <folder>_1 ... <folder>_999


def tag_nonfinite(value: Any) -> Any:
    """``value`` with non-finite floats as the strings ``"inf"``, ``"-inf"``, ``"nan"`` (JSON has none, and
    :func:`~soppi_gym.experiments.results.to_jsonable` would make them ``null``, which in a config means "the
    default": ``prior_sigma=inf`` must not read back as ``prior_sigma=null``)."""
    if isinstance(value, dict):
        return {k: tag_nonfinite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [tag_nonfinite(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return tag_nonfinite(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def _drop_nulls(value: Any) -> Any:
    # a null config value means "the default": the same run as the key left out (a key added to a config
    # group with a null value changes no run's identity; the resolved planner config holds what it resolved to)
    if isinstance(value, dict):
        return {k: _drop_nulls(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_drop_nulls(v) for v in value]
    return value


def _canonical(value: Any) -> Any:
    # plain JSON values with sorted keys, null entries left out: two configs that print the same compare equal
    plain = json.loads(json.dumps(to_jsonable(tag_nonfinite(value)), sort_keys=True, allow_nan=False))
    return _drop_nulls(plain)


_FILE_KEYS = ("path", "gradient_weights", "reference", "vecnormalize")  # agent keys that may name files


def files_read(path: str | os.PathLike[str], statistics: bool = True) -> list[Path]:
    """The files a loader reads for ``path``: of a pickle-free policy export (its folder or its ``policy.json``)
    the policy, weights and observation statistics (not its notes, ``train_result.json`` or ``CONVERSION.md``, so
    editing those is no other run); of another file the file and the ``<stem>_vecnormalize.pkl`` an SB3 agent
    picks up beside a model file; of another folder all its files. ``statistics=False``: without the statistics
    files beside the model (the agent config names its own ``vecnormalize``). Empty when nothing is there."""
    path = Path(path)
    if is_safe_export(path):
        folder = path.parent if path.name == POLICY_FILE and path.is_file() else path
        names = (POLICY_FILE, WEIGHTS_FILE, STATISTICS_FILE) if statistics else (POLICY_FILE, WEIGHTS_FILE)
        return [folder / name for name in names if (folder / name).is_file()]
    if path.is_file():
        beside = vecnormalize_path(path)
        return [path] + ([beside] if statistics and beside.is_file() else [])
    return sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else []


def content_digest(path: str | os.PathLike[str], statistics: bool = True) -> str | None:
    """A short sha256 (16 hex digits) of the files a loader reads for ``path`` (:func:`files_read`, their names
    and contents); None when nothing is there."""
    files = files_read(path, statistics)
    if not files:
        return None
    sha = hashlib.sha256()
    for file in files:
        sha.update(file.name.encode())
        with open(file, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                sha.update(block)
    return sha.hexdigest()[:16]


def file_digests(agent_config: Mapping[str, Any]) -> dict[str, str]:
    """Content hashes of the files an agent config names (``path``, ``gradient_weights``, ``reference``,
    ``vecnormalize``) and of those loaded with them (:func:`files_read`), so a retrained model at the same path is
    a different run."""
    out = {}
    named_statistics = isinstance(agent_config, Mapping) and bool(agent_config.get("vecnormalize"))
    for key in _FILE_KEYS:
        value = agent_config.get(key) if isinstance(agent_config, Mapping) else None
        if isinstance(value, str) and value and value.lower() not in ("none", "false"):
            # agent.path's statistics beside it are read only when the config names none (SB3Agent.load)
            digest = content_digest(value, statistics=not (key == "path" and named_statistics))
            if digest is not None:
                out[key] = digest
    return out


def package_version() -> str:
    """The installed distribution's version (``soppi_gym.__version__`` when it is not installed)."""
    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return soppi_gym.__version__


def run_identity(config: Mapping[str, Any], version: str | None = None,
                 assets: Mapping[str, str | os.PathLike[str]] | None = None) -> dict[str, Any]:
    """What decides a run's result: the resolved ``agent``, ``env``, ``seed`` and ``episode_steps`` of an app
    config, the ``soppi_gym`` version (default: the installed one), the content hashes of the files the agent
    config names (``files``) and, given ``assets`` (the built agent's
    :attr:`~soppi_gym.agents.base.MPCAgent.asset_files`: role -> path), the hashes of the files the agent loaded
    that the config does not name (``assets``: a task's shipped reference gait or learned model), so a retrained
    shipped model is another run. Only the app, which builds the agent, knows the ``assets``; the Hydra folder
    resolvers, which run before anything is built, compare identities without them (:func:`select_run_dir`)."""
    if OmegaConf.is_config(config):
        config = OmegaConf.to_container(config, resolve=True)
    missing = [k for k in ("agent", "env", "seed") if k not in config]
    if missing:
        raise ValueError(f"config is missing {missing}: expected the app's config (agent, env, seed, ...)")
    identity = {k: config.get(k) for k in IDENTITY_KEYS}
    identity["soppi_gym"] = package_version() if version is None else version
    files = file_digests(config.get("agent") or {})
    if files:
        identity["files"] = files
    loaded = {}
    for role, path in sorted((assets or {}).items()):
        digest = content_digest(path)
        if digest is None:
            raise ValueError(f"assets[{role!r}]: {path} holds no file; expected the file the agent loaded")
        if files.get(role) != digest:  # a file the config names is in ``files`` already
            loaded[role] = digest
    if loaded:
        identity["assets"] = loaded
    return _canonical(identity)


def _same_run(stored: Mapping[str, Any], identity: Mapping[str, Any], *, with_assets: bool) -> bool:
    # whether two identities are one run's; without ``with_assets`` as the Hydra resolvers can know it, before the
    # agent is built (the loaded assets left out)
    if not with_assets:
        stored, identity = ({k: v for k, v in i.items() if k != "assets"} for i in (stored, identity))
    return _canonical(stored) == _canonical(identity)


def identity_hash(identity: Mapping[str, Any]) -> str:
    """A short, stable hash (12 hex digits) of an identity."""
    text = json.dumps(_canonical(identity), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def record_matches(record: Mapping[str, Any], identity: Mapping[str, Any],
                   planner_config: Mapping[str, Any] | None = None, *, check_planner: bool = False) -> bool:
    """Whether a record was made by a run of this identity (and, with ``check_planner``, with this resolved
    planner config). Records written before identities were stored are compared through their config. Without
    ``check_planner`` (the Hydra resolvers' check, made before the agent is built) the identities' ``assets`` are
    not compared either: the app compares them, with the planner config, once it has built the agent."""
    stored = _stored_identity(record)
    if stored is None or not _same_run(stored, identity, with_assets=check_planner):
        return False
    return not check_planner or _canonical(record.get("planner_config")) == _canonical(planner_config)


def _stored_identity(record: Mapping[str, Any]) -> dict[str, Any] | None:
    # a record's identity: stored, or for older records derived from its config (None when it has none)
    if isinstance(record.get("identity"), dict):
        return record["identity"]
    config = record.get("config")
    if not isinstance(config, dict):
        return None
    try:
        return run_identity(config, version=(record.get("code") or {}).get("soppi_gym") or "unknown")
    except ValueError:
        return None


def _raw_record(path: Path) -> Any:
    # the JSON of a record that failed the schema, or None when it is not even JSON
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    # the dotted keys where two canonical identities differ (for the log line)
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            out += _differences(a.get(key), b.get(key), f"{prefix}{key}.")
        return out
    return [] if a == b else [f"{prefix[:-1]}: {a!r} -> {b!r}"]


def select_run_dir(base: str | Path, identity: Mapping[str, Any], planner_config: Mapping[str, Any] | None = None,
                   *, check_planner: bool = False) -> Path:
    """The folder for a run: ``base`` or the first of ``base_1``, ``base_2``, ... that holds no record, this
    run's record, or a damaged record of this run (the run redoes it). A record that fails the schema counts as
    this run's only when it is torn or partial (not a complete JSON record) or its own identity matches; a
    damaged record of other settings, or of a schema this version cannot read, is never overwritten."""
    base = Path(base)
    for n in range(_MAX_SUFFIX):
        folder = base if n == 0 else base.with_name(f"{base.name}_{n}")
        path = folder / RESULT_FILE
        if not path.exists():
            return folder
        try:
            record = load_record(path).as_dict()
        except RecordError:
            raw = _raw_record(path)
            if not isinstance(raw, dict) or raw.get("status") != "complete":
                return folder  # torn or partial: a run in flight that was killed
            stored = _stored_identity(raw)
            if stored is not None and _same_run(stored, identity, with_assets=check_planner):
                return folder  # this run's record, damaged: redone
            continue  # a damaged or newer-schema record of other settings: kept
        if record_matches(record, identity, planner_config, check_planner=check_planner):
            return folder
        if n == 0:
            stored = _stored_identity(record)
            changed = (_differences(_canonical(stored), _canonical(identity)) if stored is not None else []) or [
                "the resolved planner config"]
            log.info("%s holds a record of other settings (%s): not reusing it", folder, "; ".join(changed[:5]))
    raise ValueError(f"{base}: {_MAX_SUFFIX} folders of other settings exist; pass another folder")


def _resolved_root(root: Any) -> dict[str, Any]:
    # the identity keys of Hydra's config, the chosen agent's settings (agents.<name>) merged into agent, as the app
    # merges them (another agent's settings are no part of this run)
    merged = merge_agent_options(root)
    return {k: OmegaConf.to_container(merged[k], resolve=True) if OmegaConf.is_config(merged[k]) else merged[k]
            for k in IDENTITY_KEYS if k in merged}


def _run_dir_resolver(base: str, *, _root_: Any) -> str:
    # ${soppi_run_dir:logs/...}: Hydra's run folder, chosen before Hydra writes into it
    return str(select_run_dir(base, run_identity(_resolved_root(_root_))))


def _sweep_subdir_resolver(subdir: str, *, _root_: Any) -> str:
    # ${soppi_sweep_subdir:${hydra:job.override_dirname}}: a sweep job's folder under hydra.sweep.dir, named by its
    # overrides as experiments.overrides.job_folder_name names them (Hydra's override_dirname, the argument, where
    # the config has no overrides to name it by)
    sweep_dir = Path(str(_root_.hydra.sweep.dir))
    if OmegaConf.select(_root_, "hydra.overrides.task", default=None) is not None:
        subdir = job_folder_name(_root_)
    chosen = select_run_dir(sweep_dir / (subdir or "job"), run_identity(_resolved_root(_root_)))
    return str(chosen.relative_to(sweep_dir))


OmegaConf.register_new_resolver("soppi_run_dir", _run_dir_resolver, replace=True)
OmegaConf.register_new_resolver("soppi_sweep_subdir", _sweep_subdir_resolver, replace=True)


def _git_commit(root: Path) -> str | None:
    # the commit (+dirty) of a git checkout whose top level is ``root``; None otherwise
    try:
        top = subprocess.run(["git", "-C", str(root), "rev-parse", "--show-toplevel"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        if not top or Path(top).resolve() != root.resolve():
            return None
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip() or None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{commit}+dirty" if commit and dirty else commit


def _is_this_project(root: Path) -> bool:
    # a source checkout of soppi_gym: its pyproject names our distribution and holds the package we run
    try:
        text = (root / "pyproject.toml").read_text()
    except OSError:
        return False
    package = Path(soppi_gym.__file__).resolve().parent
    return f'name = "{DISTRIBUTION}"' in text and package.parent == root.resolve()


def code_version() -> dict[str, Any]:
    """Provenance of the code that runs: the installed distribution's version, how it was installed
    (``direct_url.json``: a local folder, editable or not, or a VCS URL and commit), and the git commit
    only when the package itself is in a git checkout of this project (never the repository of whoever
    installed it)."""
    out: dict[str, Any] = {"soppi_gym": package_version(), "install": None, "git": None}
    try:
        direct = metadata.distribution(DISTRIBUTION).read_text("direct_url.json")
    except metadata.PackageNotFoundError:
        direct = None
    if direct:
        try:
            info = json.loads(direct)
            out["install"] = {"url": info.get("url"), "editable": bool(info.get("dir_info", {}).get("editable")),
                              "commit": info.get("vcs_info", {}).get("commit_id")}
        except (ValueError, AttributeError):
            out["install"] = None
    root = Path(soppi_gym.__file__).resolve().parents[1]
    if _is_this_project(root):
        out["git"] = _git_commit(root)
    return out
