"""What ``mkdocs build`` needs beyond its configuration (``mkdocs.yml`` names this file twice).

- As a MkDocs hook: the API reference reads the sources statically (griffe), but the repository
  keeps the installed namespace's packages at the top (``envs/`` is ``forcetrack.envs``, by
  setuptools' package-dir mapping), which griffe cannot follow through an editable install. At
  start-up this hook lays ``build/api-src/forcetrack/{envs,policies,train}`` as symbolic links to
  those folders (``build/`` is ignored by git), and ``mkdocs.yml`` points mkdocstrings there.
- As a griffe extension (``PlantKeywords``): the envs' docstrings hold a ``<plant keywords>``
  line that ``forcetrack.envs.keywords.document_plant_keywords`` fills from the plant table at
  import; the extension fills it the same way, so the page shows what ``help()`` shows.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import griffe
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent
API_SRC = ROOT / "build" / "api-src" / "forcetrack"
PACKAGES = ("envs", "policies", "train")
MARKER = "<plant keywords>"


def on_startup(**_: Any) -> None:
    API_SRC.mkdir(parents=True, exist_ok=True)
    for name in PACKAGES:
        link = API_SRC / name
        if link.is_symlink() and link.resolve() == ROOT / name:
            continue
        if link.is_symlink():
            link.unlink()
        link.symlink_to(ROOT / name, target_is_directory=True)


RESULT_FILES = ("*.png", "*.md")


def on_files(files: Files, *, config: Any) -> Files:
    for pattern in RESULT_FILES:
        for path in sorted((ROOT / "results").rglob(pattern)):
            uri = path.relative_to(ROOT).as_posix()
            files.append(File(uri, str(ROOT), config["site_dir"], config["use_directory_urls"]))
    return files


class PlantKeywords(griffe.Extension):
    """Fill a class docstring's ``<plant keywords>`` line as the env module does at import."""

    def on_class_members(self, *, cls: griffe.Class, **_: Any) -> None:
        if cls.docstring is None or MARKER not in cls.docstring.value:
            return
        from forcetrack.envs.keywords import plant_keyword_docs

        lines = cls.docstring.value.splitlines()
        for k, line in enumerate(lines):
            if line.strip() == MARKER:
                lines[k] = plant_keyword_docs(line[: line.index(MARKER)])
        cls.docstring.value = "\n".join(lines)
