"""MkDocs hook: the repository files that live outside ``docs/`` become pages of the site.

``results/`` (each folder's ``README.md`` and generated ``report.md``, with the figures and logs beside them) and
``ARCHITECTURE.md`` stay where they are; the site serves them at their repository paths (``results/…``,
``ARCHITECTURE.md``). Every markdown file keeps links that are right relative to the file itself, so they work on
a code host as well; this hook rewrites the links between ``docs/`` and the served files into site paths.
A link to a repository file that is not served is reported as a warning (so ``mkdocs build --strict`` fails):
name it as code instead, or add it to ``SERVED``.

Also: Sphinx roles in docstrings (``:func:`x```) render as plain code in the API reference.
"""

from __future__ import annotations

import logging
import os
import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File

SERVED = ("ARCHITECTURE.md", "results")
"""Repository paths (files or folders) served by the site besides ``docs/``."""
_SKIPPED_DIRS = re.compile(r"^(\..*|__pycache__|runs|.*_runs)$")  # hidden, caches, regenerated run records
_LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)(\))")
_FENCE = re.compile(r"^\s*(```|~~~)")
_SPHINX_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|attr|data|mod|exc|obj|const):<code>~?")

log = logging.getLogger("mkdocs.hooks.repo_files")


def _root(config) -> Path:
    return Path(config["config_file_path"]).resolve().parent


def _served_paths(root: Path):
    for entry in SERVED:
        path = root / entry
        if path.is_file():
            yield entry
        for folder, dirs, names in os.walk(path):
            dirs[:] = sorted(d for d in dirs if not _SKIPPED_DIRS.match(d))
            for name in sorted(names):
                if not name.startswith("."):
                    yield (Path(folder) / name).relative_to(root).as_posix()


def on_files(files, config):
    root = _root(config)
    for rel in _served_paths(root):
        if files.get_file_from_path(rel) is not None:
            log.warning(f"'{rel}' exists both in docs/ and in the repository root; the site keeps docs/'s")
            continue
        files.append(File(rel, str(root), config["site_dir"], config["use_directory_urls"]))
    return files


def _site_path(real: Path, root: Path, docs_dir: Path, files) -> str | None:
    """The site path of the repository file ``real``, or None when the site does not serve it."""
    if real.is_relative_to(docs_dir):
        return real.relative_to(docs_dir).as_posix()
    if real.is_relative_to(root):
        rel = real.relative_to(root).as_posix()
        if files.get_file_from_path(rel) is not None:
            return rel
    return None


def on_page_markdown(markdown, page, config, files):
    root = _root(config)
    docs_dir = Path(config["docs_dir"]).resolve()
    source_dir = Path(page.file.abs_src_path).resolve().parent
    page_dir = posixpath.dirname(page.file.src_uri)

    def rewrite(match: re.Match) -> str:
        target = match.group(2)
        if re.match(r"^([a-z][a-z0-9+.-]*:|#|/)", target, re.IGNORECASE):
            return match.group(0)  # a URL, an anchor of this page or a site-absolute path: mkdocs checks those
        path, sep, fragment = target.partition("#")
        real = Path(os.path.normpath(source_dir / path))
        site = _site_path(real, root, docs_dir, files)
        if site is None:
            if real.is_relative_to(root) and not real.is_relative_to(docs_dir):
                where = "exists" if real.exists() else "does not exist"
                log.warning(f"{page.file.src_uri}: the link '{target}' points at '{real.relative_to(root)}' "
                            f"({where}), which the site does not serve: write it as code, or serve it in docs/hooks.py")
            return match.group(0)
        if site == posixpath.normpath(posixpath.join(page_dir, path)):
            return match.group(0)  # already right in the site
        new = posixpath.relpath(site, page_dir or ".") + sep + fragment
        return match.group(1) + new + match.group(3)

    out, fenced = [], False
    for line in markdown.splitlines(keepends=True):
        if _FENCE.match(line):
            fenced = not fenced
        out.append(line if fenced else _LINK.sub(rewrite, line))
    return "".join(out)


def on_page_content(html, page, config, files):
    return _SPHINX_ROLE.sub("<code>", html)
