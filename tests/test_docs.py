"""The README and the docs cannot go stale silently.

- The config-group lists (README.md and docs/experiments.md) name every config of soppi_gym/hydra_configs/ and
  every installed Hydra launcher and sweeper, and nothing else (a plugin that is not installed must name its extra).
- Every relative link in README.md and ARCHITECTURE.md points at a file of the repository, and every ``#anchor``
  at a heading of its page.
- Nothing cites a file outside the repository.
- The README names exactly the two set-up commands, ``make demo`` and ``make test``.

The docs site itself (every page, link and docstring) is checked by ``mkdocs build --strict`` in ``make test``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "soppi_gym" / "hydra_configs"
LISTS = ["README.md", "docs/experiments.md"]
_BLOCK = re.compile(r"<!-- config-groups\b.*?-->\n(.*?)<!-- /config-groups -->", re.DOTALL)
_ITEM = re.compile(r"^- `([a-z_/]+)/`(.*?)(?=^- |\Z)", re.DOTALL | re.MULTILINE)
_EXTRA = re.compile(r"`([a-z0-9_]+)` \(extra `([a-z0-9_]+)`\)")
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
# picked automatically (the agent and env choices; train_sb3 reads sb3_hyperparams/<algo>.yaml as data), never by hand
GROUPS_NOT_LISTED = {"hyperparams", "sb3_hyperparams"}
HYDRA_GROUPS = ["hydra/launcher", "hydra/sweeper"]


def documented_groups(relpath: str) -> dict[str, tuple[set[str], dict[str, str]]]:
    """The list in ``relpath``: group -> (the option names, {option: extra} for those marked "(extra `x`)")."""
    text = (ROOT / relpath).read_text(encoding="utf-8")
    blocks = _BLOCK.findall(text)
    assert len(blocks) == 1, f"{relpath}: expected one <!-- config-groups --> … <!-- /config-groups --> block"
    groups = {}
    for group, body in _ITEM.findall(blocks[0]):
        extras = dict(_EXTRA.findall(body))
        names = set(re.findall(r"`([a-z0-9_]+)`", re.sub(r"\([^)]*\)", "", body)))
        assert group not in groups, f"{relpath}: the group {group}/ is listed twice"
        groups[group] = (names, extras)
    return groups


def yaml_groups() -> dict[str, set[str]]:
    return {
        folder.name: {path.stem for path in folder.glob("*.yaml")}
        for folder in sorted(CONFIGS.iterdir())
        if folder.is_dir() and folder.name not in GROUPS_NOT_LISTED and not folder.name.startswith("_")
    }


@pytest.fixture(scope="module")
def installed_hydra_options() -> dict[str, set[str]]:
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):  # without importing soppi_gym
        loader = GlobalHydra.instance().config_loader()
        return {group: set(loader.get_group_options(group)) for group in HYDRA_GROUPS}


@pytest.mark.parametrize("relpath", LISTS)
def test_config_group_list_names_every_config(relpath):
    documented = documented_groups(relpath)
    on_disk = yaml_groups()
    assert set(documented) == set(on_disk) | set(HYDRA_GROUPS), f"{relpath}: the groups listed"
    for group, names in on_disk.items():
        listed = documented[group][0]
        assert listed == names, (
            f"{relpath}: {group}/ lists {sorted(listed)}; soppi_gym/hydra_configs/{group}/ has {sorted(names)} "
            f"(missing: {sorted(names - listed)}, not there: {sorted(listed - names)})"
        )


@pytest.mark.parametrize("relpath", LISTS)
def test_config_group_list_names_the_hydra_plugins(relpath, installed_hydra_options):
    documented = documented_groups(relpath)
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    extras = pyproject["project"]["optional-dependencies"]
    for group in HYDRA_GROUPS:
        listed, needs_extra = documented[group]
        installed = installed_hydra_options[group]
        assert installed <= listed, f"{relpath}: {group}/ does not list the installed {sorted(installed - listed)}"
        for name in sorted(listed - installed):
            assert name in needs_extra, f"{relpath}: {group}/{name} is not installed and names no extra"
        for name, extra in needs_extra.items():
            assert extra in extras, f"{relpath}: {group}/{name} names the extra {extra!r}, which pyproject lacks"
            assert any(req.startswith("hydra-") for req in extras[extra]), f"{extra!r} installs no Hydra plugin"


def _slug(heading: str) -> str:
    """GitHub's (and MkDocs') anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    return re.sub(r"\s", "-", re.sub(r"[^\w\s-]", "", text))


def _links(relpath: str) -> list[str]:
    text = (ROOT / relpath).read_text(encoding="utf-8")
    text = re.sub(r"^```.*?^```", "", text, flags=re.DOTALL | re.MULTILINE)  # no links inside code blocks
    return _LINK.findall(text)


def _anchors(path: Path) -> set[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(encoding="utf-8"), flags=re.DOTALL | re.MULTILINE)
    return {_slug(h) for h in re.findall(r"^#+ (.+)$", text, flags=re.MULTILINE)}


@pytest.mark.parametrize("relpath", ["README.md", "ARCHITECTURE.md"])
def test_relative_links_point_at_files_of_the_repository(relpath):
    broken = []
    for target in _links(relpath):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE):
            continue  # a URL
        path, _, anchor = target.partition("#")
        file = (ROOT / relpath).parent / path if path else ROOT / relpath
        resolved = file.resolve()
        if not resolved.is_relative_to(ROOT):
            broken.append(f"{target} (outside the repository)")
        elif not resolved.exists():
            broken.append(f"{target} (no such file)")
        elif anchor and resolved.suffix == ".md" and anchor not in _anchors(resolved):
            broken.append(f"{target} (no heading #{anchor})")
    assert not broken, f"{relpath}: broken links: {broken}"


def test_nothing_cites_a_file_outside_the_repository():
    paths = ["README.md", "ARCHITECTURE.md", *ROOT.glob("docs/**/*.md"), *ROOT.glob("results/**/README.md"),
             *CONFIGS.glob("**/*.yaml")]
    found = []
    for path in paths:
        path = ROOT / path
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"\.\./shared\b|\bFACTS\b", line):
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not found, "cite the paper (arXiv:2511.02015) or a page of this repository instead:\n" + "\n".join(found)


def test_readme_names_exactly_the_two_set_up_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Set-up: the two commands", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```bash\n(.*?)```", section, re.DOTALL).group(1)
    commands = [line.split("#")[0].strip() for line in block.splitlines() if line.strip()]
    assert commands == ["make demo", "make test"]
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    assert re.search(r"^demo:", makefile, re.MULTILINE) and re.search(r"^test:", makefile, re.MULTILINE)


def test_readme_stays_an_entry_point():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").count("\n")
    assert lines < 300, f"README.md has {lines} lines: move detail to a page of docs/"
