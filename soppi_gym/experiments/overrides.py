"""The app's command line: per-agent settings, sweep folder names, and "did you mean" for unknown names.

**Per-agent settings.** ``agents.<name>.<key>=value`` sets ``key`` for the agent of that name only (its
``agent.name``: the noisy and autograd variants share their planner's), so planners and SB3 policies share one
sweep: ``python -m soppi_gym -m agent=mppi,soppi,sb3 agents.sb3.path=<export folder> 'seed=range(2)'``
(``agent.path=`` would reach MPPI and SOPPI too, which have no such key). :func:`merge_agent_options` merges the
chosen agent's settings into ``agent`` (they win over ``agent.<key>`` and the per-env ``hyperparams`` files) and
drops the mapping, so another agent's settings are no part of a run's config, identity or folder; a key the
chosen agent does not have is refused by name. The mapping is the config ``agent_options`` that
:func:`register_agent_options` stores (open: Hydra takes ``agents.<name>.<key>=`` without ``+``).

**Sweep folders** are named by their overrides as Hydra names them (``${hydra:job.override_dirname}``), with
three changes (:func:`job_folder_name`): a per-agent setting is named as the key it sets (``agent.<key>=...``,
and only in the folders of its agent); an SB3 policy is named by its algorithm and export folder
(``policy=ppo_cartpole_swingup_0``, not its path); an env chosen by its Gymnasium id by its config's name
(``env=cartpole_swingup`` for ``env=soppi_gym/CartPoleSwingUp-v0``: the same run as ``env=cartpole_swingup``).

**Unknown names.** :func:`check_command_line` composes the config of every choice the command sweeps over
before Hydra runs and raises :class:`OverrideError`, one line naming the closest valid names (``difflib``), for
an unknown key (``agent.horizn=30``: did you mean agent.horizon?), a key some swept choices lack, an unknown
config-group choice (``agent=mpi``, ``env=Reacher-v9``) or an unknown per-agent setting.
"""

from __future__ import annotations

import difflib
import itertools
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_module
from hydra._internal.utils import get_args_parser  # Hydra's own parser of its flags (-m, --config-dir, ...)
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.core.object_type import ObjectType
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import InterpolationResolutionError

from soppi_gym.agents import AGENTS
from soppi_gym.agents.sb3_files import POLICY_FILE, SB3_ALGORITHMS, algorithm_from_zip
from soppi_gym.experiments.env_ids import is_env_id

__all__ = [
    "AGENT_NAMES",
    "AGENT_OPTIONS",
    "CONFIG_MODULE",
    "OverrideError",
    "check_command_line",
    "check_overrides",
    "closest",
    "job_folder_name",
    "merge_agent_options",
    "policy_name",
    "register_agent_options",
]

AGENT_OPTIONS = "agents"
"""The top-level key of the per-agent settings: ``agents.<agent name>.<key>=value``."""

AGENT_NAMES = tuple(sorted([*AGENTS, "sb3"]))
"""The names ``agents.<name>`` takes: the agents' ``agent.name`` (the planners' and ``sb3``)."""

CONFIG_MODULE = "soppi_gym.hydra_configs"
"""The package holding the app's configs."""

_MAX_COMBINATIONS = 64  # group choices composed to check a sweep's keys (the first ones, when it sweeps over more)
_MAX_POLICY_JSON = 1 << 20  # bytes of policy.json read for a policy's algorithm


class OverrideError(ValueError):
    """A command-line override naming a key, config-group choice or agent that does not exist; its message is
    one line that names the closest valid names."""


def closest(word: str, candidates: Iterable[str], n: int = 3) -> list[str]:
    """The (at most ``n``) candidates closest to ``word``, closest first: ``difflib``'s ratio ≥ 0.6 and within 0.1
    of the best one's (``Reacher-v9``: ``Reacher-v5``, ``Reacher-v4``, ``Reacher-v2``; not every ``…-v0``)."""
    matches = difflib.get_close_matches(word, sorted(set(candidates)), n=n, cutoff=0.6)
    ratios = [difflib.SequenceMatcher(None, word, match).ratio() for match in matches]
    return [match for match, ratio in zip(matches, ratios, strict=True) if ratio >= ratios[0] - 0.1]


def _either(names: Sequence[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


def _hint(word: str, candidates: Iterable[str], what: str = "valid") -> str:
    # "did you mean a, b or c?" or, with no close name, the valid names (at most 12)
    candidates = sorted(set(candidates))
    close = closest(word, candidates)
    if close:
        return f"did you mean {_either(close)}?"
    shown = ", ".join(candidates[:12]) + (", ..." if len(candidates) > 12 else "")
    return f"no close name ({what}: {shown})"


# -- per-agent settings ----------------------------------------------------------------------------------------
def register_agent_options() -> None:
    """Store the config ``agent_options`` (``agents: {}``, open to new keys) that the app's ``config.yaml``
    lists in its defaults, so ``agents.<name>.<key>=value`` needs no ``+``."""
    node = OmegaConf.create({AGENT_OPTIONS: {}})
    OmegaConf.set_struct(node[AGENT_OPTIONS], False)
    ConfigStore.instance().store(name="agent_options", node=node, provider="soppi_gym")


def _check_options(options: Any) -> dict[str, dict[str, Any]]:
    if not isinstance(options, Mapping):
        raise ValueError(f"{AGENT_OPTIONS} must map agent names to settings (e.g. {AGENT_OPTIONS}.sb3.path=<folder>), "
                         f"got {options!r}")
    out = {}
    for name, settings in options.items():
        if name not in AGENT_NAMES:
            raise ValueError(f"{AGENT_OPTIONS}.{name}: not an agent name; {_hint(str(name), AGENT_NAMES, 'names')} "
                             f"(settings are keyed by agent.name: {', '.join(AGENT_NAMES)})")
        if settings is None:
            settings = {}
        if not isinstance(settings, Mapping):
            raise ValueError(f"{AGENT_OPTIONS}.{name} must map keys of agent {name} to values, got {settings!r}")
        if "name" in settings:
            raise ValueError(f"{AGENT_OPTIONS}.{name}.name: the agent is chosen with agent=<config>, not set")
        out[str(name)] = dict(settings)
    return out


def merge_agent_options(config: Any) -> Any:
    """``config`` with ``agents.<agent.name>`` merged into ``agent`` and the ``agents`` mapping (and any ``hydra``
    node) left out; a DictConfig for a DictConfig (unresolved: interpolations resolve afterwards, in the merged
    config), a dict for a mapping. Without an ``agents`` key it is ``config`` as it is (less ``hydra``).

    Raises:
        ValueError: ``agents`` is not a mapping of agent names to mappings, or the chosen agent's settings name a
            key its config does not have (naming the closest keys).
    """
    is_config = OmegaConf.is_config(config)
    plain = OmegaConf.to_container(config, resolve=False) if is_config else dict(config)
    plain.pop("hydra", None)
    options = _check_options(plain.pop(AGENT_OPTIONS, None) or {})
    agent = plain.get("agent")
    if isinstance(agent, Mapping):
        name = agent.get("name")
        settings = options.get(name) if isinstance(name, str) else None
        if settings:
            unknown = [key for key in settings if key not in agent]
            if unknown:
                raise ValueError(f"{AGENT_OPTIONS}.{name}.{unknown[0]}: agent {name} has no key {unknown[0]!r}; "
                                 f"{_hint(unknown[0], agent, 'its keys')}")
            plain["agent"] = {**agent, **settings}
    return OmegaConf.create(plain) if is_config else plain


# -- sweep folder names ------------------------------------------------------------------------------------
def _clean(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.\-]+", "_", text).strip("_.") or "policy"


def _export_algorithm(folder: Path) -> str | None:
    # the algorithm an export's policy.json names (untrusted JSON: only a known name counts)
    path = folder / POLICY_FILE
    try:
        if not path.is_file() or path.stat().st_size > _MAX_POLICY_JSON:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    algorithm = data.get("algorithm") if isinstance(data, dict) else None
    return algorithm if algorithm in SB3_ALGORITHMS else None


def policy_name(agent_config: Mapping[str, Any]) -> str:
    """A short name of an SB3 agent config's policy for folder names: ``<algorithm>_<export folder>``
    (``ppo_cartpole_swingup_0`` for ``logs/train_sb3/ppo/cartpole_swingup_0``); a zip is named by its file (by its
    folder when the file is SB3's ``model.zip``). The algorithm comes from the export's ``policy.json`` (or the
    zip's JSON), else ``agent.algo``, and is left out when neither names one."""
    path = Path(str(agent_config.get("path")))
    algorithm = agent_config.get("algo")
    if path.suffix == ".zip":
        name = path.parent.name if path.stem == "model" and path.parent.name else path.stem
        if algorithm is None and path.is_file():
            try:
                algorithm = algorithm_from_zip(path)
            except (OSError, ValueError, KeyError):
                algorithm = None
    else:
        folder = path.parent if path.name == POLICY_FILE else path
        name = folder.name
        algorithm = _export_algorithm(folder) or algorithm
    return _clean(f"{algorithm}_{name}" if isinstance(algorithm, str) and algorithm else name)


def job_folder_name(root: Any) -> str:
    """A sweep job's folder name from its Hydra config (the app's config with its ``hydra`` node): Hydra's
    ``job.override_dirname`` (the overrides, sorted, without ``exclude_keys``), where ``agents.<name>.<key>=v`` is
    ``agent.<key>=v`` in the folders of agent ``<name>`` and left out of the others', an SB3 agent's
    ``agent.path`` is ``policy=`` :func:`policy_name` (its ``agent.vecnormalize`` the file's name), and ``env=<a
    Gymnasium id>`` is ``env=<env.name>``."""
    hydra = root.hydra
    naming = hydra.job.config.override_dirname
    exclude = set(naming.exclude_keys or ())
    merged = merge_agent_options(root)
    agent = OmegaConf.to_container(merged.agent, resolve=True) if isinstance(merged.get("agent"), DictConfig) else {}
    name = agent.get("name")
    env_name = OmegaConf.select(merged, "env.name", default=None)
    parser = OverridesParser.create()
    lines = []
    for line in hydra.overrides.task:
        override = parser.parse_override(line)
        key = override.key_or_group
        head, equals, value = line.partition("=")
        sign = head[: len(head) - len(head.lstrip("+~"))]
        if key.startswith(f"{AGENT_OPTIONS}."):
            _, owner, *rest = key.split(".", 2)
            if owner != name:
                continue  # another agent's setting
            if rest and equals:
                key = f"agent.{rest[0]}"
                line = f"{sign}{key}={value}"
        if key in exclude:
            continue
        if name == "sb3" and equals and key == "agent.path" and agent.get("path"):
            line = f"policy={policy_name(agent)}"
        elif name == "sb3" and equals and key == "agent.vecnormalize" and isinstance(agent.get("vecnormalize"), str):
            line = f"{key}={_clean(Path(agent['vecnormalize']).name)}"
        elif key == "env" and equals and is_env_id(value) and env_name:
            line = f"env={env_name}"
        lines.append(line)
    return re.sub("[=]", str(naming.kv_sep), str(naming.item_sep).join(sorted(lines)))


# -- did you mean --------------------------------------------------------------------------------------------
def _child(node: Any, key: str) -> Any:
    # a config node's child, unresolved; None when there is none
    if isinstance(node, DictConfig):
        return node._get_node(key) if key in list(node) else None
    if isinstance(node, ListConfig) and key.isdigit() and int(key) < len(node):
        return node._get_node(int(key))
    return None


def _exists(cfg: DictConfig, key: str) -> bool:
    node: Any = cfg
    for part in key.split("."):
        node = _child(node, part)
        if node is None:
            return False
    return True


def _keys(node: Any, prefix: str = "") -> list[str]:
    # every dotted key of a config (mappings only), unresolved
    out = []
    if isinstance(node, DictConfig):
        for key in node:
            if not prefix and key == "hydra":
                continue
            name = f"{prefix}{key}"
            out.append(name)
            out += _keys(node._get_node(key), f"{name}.")
    return out


def _key_hint(cfg: DictConfig, key: str) -> str:
    # the closest names at the first missing level that make a whole key (agent.horizn -> agent.horizon), else the
    # closest names at that level (env.kwarg.x -> env.kwargs), else the closest dotted keys of the whole config
    # other than the key's own parents (horizon -> agent.horizon)
    parts = key.split(".")
    node: Any = cfg
    level: list[str] = []
    whole: list[str] = []
    prefix = ""
    for depth, part in enumerate(parts):
        child = _child(node, part)
        if child is None:
            prefix = ".".join(parts[:depth])
            siblings = [str(k) for k in node if depth or k != "hydra"] if isinstance(node, DictConfig) else []
            level = [f"{prefix}.{s}" if prefix else s for s in closest(part, siblings)]
            rest = ".".join(parts[depth + 1:])
            whole = [name for name in (f"{n}.{rest}" if rest else n for n in level) if _exists(cfg, name)]
            break
        node = child
    names = whole or level or [n for n in closest(key, _keys(cfg)) if not key.startswith(f"{n}.")]
    if names:
        return f"did you mean {_either(names)}?"
    if not isinstance(node, DictConfig):
        return f"no close name ({prefix} is a value, not a mapping)"
    if len(node):
        return f"no close name ({prefix or 'top-level'} keys: {', '.join(map(str, node))})"
    return "no close name"


def _child_path(cfg: DictConfig, key: str) -> Any:
    node: Any = cfg
    for part in key.split(".") if key else []:
        node = _child(node, part)
        if node is None:
            return None
    return node


def _values(override: Override, options: list[str]) -> list[str] | None:
    # the choices of a group override (a sweep's every value); None when they cannot be listed
    if override.is_delete():
        return []
    if not override.is_sweep_override():
        value = override.get_value_element_as_str()
        return [] if value in (None, "null") else [value]
    if override.value_type is not None and override.value_type.name == "GLOB_CHOICE_SWEEP":
        return list(override.value().filter(options))
    try:
        return list(override.sweep_string_iterator())
    except Exception:  # an interval or another sweep of no listed values
        return None


class _Checker:
    """Composes the app's config for the command line's choices (inside an initialized Hydra)."""

    def __init__(self, config_name: str, search: list[str]) -> None:
        self.config_name = config_name
        self.search = search
        self.loader = GlobalHydra.instance().config_loader()
        self.cache: dict[tuple[str, ...], DictConfig | None] = {}

    def options(self, group: str) -> list[str]:
        # a group's choices, with those of its subgroups as "sub/choice" (the Gymnasium ids with a namespace)
        out = list(self.loader.get_group_options(group, ObjectType.CONFIG, self.config_name, self.search))
        for sub in self.loader.get_group_options(group, ObjectType.GROUP, self.config_name, self.search):
            out += [f"{sub}/{choice}" for choice in self.options(f"{group}/{sub}")]
        return out

    def compose(self, overrides: Sequence[str]) -> DictConfig | None:
        key = tuple(overrides)
        if key not in self.cache:
            try:
                self.cache[key] = compose(self.config_name, overrides=[*overrides, *self.search])
            except Exception:  # anything else that fails is Hydra's to report, with its own message
                self.cache[key] = None
        return self.cache[key]


def _group_line(override: Override, value: str) -> str:
    sign = "+" if override.is_add() else "++" if override.is_force_add() else ""
    package = f"@{override.package}" if override.package else ""
    return f"{sign}{override.key_or_group}{package}={value}"


def _describe(lines: Sequence[str]) -> str:
    # where a key was looked for: " (agent=mppi env=hopper)", or nothing for the default choices
    return f" ({' '.join(lines)})" if lines else ""


def check_overrides(overrides: Sequence[str], config_name: str = "config", config_dir: str | None = None) -> None:
    """Check command-line overrides against the app's configs (``config_name`` of :data:`CONFIG_MODULE`, plus
    ``config_dir`` as ``--config-dir`` adds it) before Hydra runs them.

    Every config-group choice must exist (every value of a sweep, e.g. ``agent=mppi,soppi,sb3``); every key
    override (``key=value``, ``~key``; not ``+key=``, which adds one) must be a key of the config composed for every
    combination of the swept choices; every ``agents.<name>.<key>`` must name an agent and a key of its config;
    the agent and env of each combination must resolve (a file ``${soppi_asset:…}`` names must ship). Keys under
    ``hydra.`` and anything this check cannot compose are left to Hydra.

    Raises:
        OverrideError: one line naming the override and the closest valid names.
    """
    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except Exception:  # a grammar error: Hydra's own message says where
        return
    search = [o.input_line for o in parsed if o.key_or_group == "hydra.searchpath"]
    if config_dir is not None:
        if search:
            return  # both --config-dir and hydra.searchpath: left to Hydra
        search = [f"hydra.searchpath=[file://{Path(config_dir).resolve()}]"]
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        _check(_Checker(config_name, search), parsed)


def _check(checker: _Checker, parsed: list[Override]) -> None:
    groups: list[tuple[Override, list[str]]] = []
    keys: list[Override] = []
    listable = True
    for override in parsed:
        key = override.key_or_group
        if key.startswith("hydra.") or key == "hydra":
            continue
        options = checker.options(key) if "." not in key else []
        if not options:
            keys.append(override)
            continue
        values = _values(override, options)
        if values is None:
            listable = False
            continue
        for value in values:
            if value not in options:
                what = "env config or registered Gymnasium id" if key == "env" else f"{key} choices"
                raise OverrideError(f"unknown {key} {value!r}: {_hint(value, options, what)}")
        if not override.is_delete():
            groups.append((override, values))
    if not listable:
        return
    combinations = [[_group_line(o, v) for (o, _), v in zip(groups, values, strict=True)]
                    for values in itertools.islice(itertools.product(*(vs for _, vs in groups)), _MAX_COMBINATIONS)]
    added = [o.key_or_group for o in keys if o.is_add() or o.is_force_add()]
    for override in keys:
        key = override.key_or_group
        if override.is_add() or override.is_force_add() or any(key == a or key.startswith(f"{a}.") for a in added):
            continue
        if key.startswith(f"{AGENT_OPTIONS}.") and _has_options(checker.compose(combinations[0])):
            _check_agent_option(checker, override, combinations[0])
            continue
        composed = [(lines, cfg) for lines in combinations if (cfg := checker.compose(lines)) is not None]
        missing = [(lines, cfg) for lines, cfg in composed if not _exists(cfg, key)]
        if not missing:
            continue
        having = [(lines, cfg) for lines, cfg in composed if _exists(cfg, key)]
        where, first = _describe(missing[0][0]), missing[0][1]
        if having and key.startswith("agent."):
            names = sorted({str(OmegaConf.select(cfg, "agent.name")) for _, cfg in having})
            value = override.input_line.partition("=")[2]
            alternatives = _either([f"{AGENT_OPTIONS}.{n}.{key.removeprefix('agent.')}={value}" for n in names])
            raise OverrideError(f"{key} is not a key of the agent{where}: set it for the agents that have it with "
                                f"{alternatives}")
        if having:
            raise OverrideError(f"{key} is a key with {' '.join(having[0][0])} but not with {' '.join(missing[0][0])}: "
                                "sweep those choices separately")
        if key.startswith("env.kwargs.") and _exists(first, "env.kwargs"):
            listed = _keys(_child_path(first, "env.kwargs"), "env.kwargs.")
            close = closest(key, listed)
            hint = f"did you mean {_either(close)}?" if close else (
                f"add a gym.make keyword the env config does not list with +{override.input_line.lstrip('~')}")
            raise OverrideError(f"unknown key {key!r}{where}: {hint}")
        hints = [_key_hint(cfg, key) for _, cfg in missing]
        raise OverrideError(f"unknown key {key!r}{where}: "
                            f"{next((h for h in hints if h.startswith('did you mean')), hints[0])}")
    settings = [line for o in keys if (line := _first_line(o)) is not None]
    for lines in combinations:
        _check_resolves(checker.compose([*lines, *settings]), lines)


def _first_line(override: Override) -> str | None:
    # a key override with a sweep's first value (None: a sweep of no listed values, an interval)
    if not override.is_sweep_override():
        return override.input_line
    values = _values(override, [])
    if not values:
        return None
    head = override.input_line.partition("=")[0]
    return f"{head}={values[0]}"


def _check_resolves(cfg: DictConfig | None, lines: list[str]) -> None:
    # the agent and env a run would get resolve (a shipped file named by ${soppi_asset:...} may be missing)
    if cfg is None or not isinstance(cfg.get("agent"), DictConfig):
        return
    merged = merge_agent_options(cfg)
    name = merged.agent.get("name")
    for field in merged.agent:
        if OmegaConf.is_missing(merged.agent, field):  # ??? in the agent's config: a value it cannot run without
            raise OverrideError(f"agent.{field}{_describe(lines)} has no value: give it with "
                                f"{AGENT_OPTIONS}.{name}.{field}=... (or agent.{field}=... where {name} is the only "
                                "agent)")
    for key in ("agent", "env"):
        try:
            OmegaConf.to_container(merged[key], resolve=True)
        except InterpolationResolutionError as error:
            # a resolver's ValueError (OmegaConf's message: "ValueError raised while resolving interpolation: ...")
            head, _, message = str(error).splitlines()[0].partition("ValueError raised while resolving interpolation: ")
            if head or not message or "HydraConfig was not set" in message:
                return  # left to Hydra (or to the run, where the app reports it)
            raise OverrideError(f"{error.full_key or key}{_describe(lines)}: {message}") from None


def _has_options(cfg: DictConfig | None) -> bool:
    # whether a config has the agents mapping (the app's does; one without it checks agents.* as any key)
    return cfg is not None and AGENT_OPTIONS in list(cfg)


def _check_agent_option(checker: _Checker, override: Override, lines: list[str]) -> None:
    # agents.<name>.<key>=value: a known agent name and a key of its config
    parts = override.key_or_group.split(".", 2)
    if len(parts) < 2:
        return
    name = parts[1]
    if name not in AGENT_NAMES:
        choice = checker.compose([line for line in lines if not line.startswith("agent=")] + [f"agent={name}"])
        if choice is not None:
            real = OmegaConf.select(choice, "agent.name")
            raise OverrideError(f"{AGENT_OPTIONS}.{name}: settings are keyed by agent.name, and agent={name} is "
                                f"{real!r}: use {AGENT_OPTIONS}.{real}.{'.'.join(parts[2:]) or '<key>'}=...")
        raise OverrideError(f"{AGENT_OPTIONS}.{name} names no agent: {_hint(name, AGENT_NAMES, 'agent names')}")
    if len(parts) < 3:
        return
    key = parts[2].split(".")[0]
    cfg = checker.compose([line for line in lines if not line.startswith("agent=")] + [f"agent={name}"])
    if cfg is None:
        return
    if key == "name":
        raise OverrideError(f"{override.key_or_group}: the agent is chosen with agent=<config>, not set")
    names = [str(k) for k in cfg.agent]
    if key not in names:
        close = closest(key, names)
        hint = (f"did you mean {_either([f'{AGENT_OPTIONS}.{name}.{c}' for c in close])}?" if close
                else f"no close name (its keys: {', '.join(names)})")
        raise OverrideError(f"unknown key {override.key_or_group!r}: agent {name} has no key {key!r}; {hint}")


def check_command_line(argv: Sequence[str], config_name: str) -> None:
    """:func:`check_overrides` on an entry point's arguments (Hydra's flags parsed as Hydra parses them):
    ``--config-name`` and ``--config-dir`` are honoured; ``--help``, ``--hydra-help``, ``--info``, ``--version``,
    ``--shell-completion``, ``--experimental-rerun`` and ``--config-path`` skip the check.

    Raises:
        OverrideError: see :func:`check_overrides`.
    """
    if "--version" in argv:
        return
    try:
        args, _ = get_args_parser().parse_known_args(list(argv))
    except SystemExit:  # a usage error: Hydra reports it
        return
    if (args.help or args.hydra_help or args.info or args.shell_completion or args.experimental_rerun
            or args.config_path):
        return
    check_overrides(args.overrides, config_name=args.config_name or config_name, config_dir=args.config_dir)
