"""The README and the docs pages: their Python examples run and print exactly what the page shows
under them; the README stays a newcomer's page (≤ 250 lines, the Makefile's install, a table of
contents of the site); no page refers to what a reader cannot see."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
# A ```python block directly followed by a plain ``` block: the code and its printed output
# (neither spans a fence: a block without output is not paired with a later one's).
EXAMPLE = re.compile(r"```python\n((?:(?!```).)*)```\s*\n```\n((?:(?!```).)*)```", re.DOTALL)


def pages() -> list[Path]:
    return [README, *sorted((ROOT / "docs").glob("*.md"))]


def examples() -> list[tuple[str, str, str]]:
    return [
        (page.relative_to(ROOT).as_posix(), code, expected)
        for page in pages()
        for code, expected in EXAMPLE.findall(page.read_text())
    ]


def test_the_readme_has_its_example_and_the_pages_theirs():
    where = [page for page, _, _ in examples()]
    assert where.count("README.md") >= 1
    assert len(where) >= 6


@pytest.mark.slow
@pytest.mark.parametrize(
    ("page", "code", "expected"), examples(), ids=lambda v: v.split("\n")[0][:30]
)
def test_example_prints_what_its_page_says(page, code, expected):
    if "stable_baselines3" in code:
        pytest.importorskip("stable_baselines3")
    env = {**os.environ, "OMP_WAIT_POLICY": "PASSIVE"}
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, (page, result.stderr)
    assert result.stdout == expected, page


def test_the_readme_is_short():
    assert len(README.read_text().splitlines()) <= 250


def test_the_by_hand_install_has_the_makefiles_extras():
    extras = re.search(r"^EXTRAS \?= (\S+)$", (ROOT / "Makefile").read_text(), re.M).group(1)
    text = README.read_text()
    assert f'pip install -e ".[{extras}]"' in text
    assert "--index-url https://download.pytorch.org/whl/cpu" in text
    assert "TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu" in text


def test_the_readme_lists_every_page_of_the_site():
    yaml = pytest.importorskip("yaml")
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text().replace("!!python", "#"))

    def leaves(nav) -> list[str]:
        out = []
        for entry in nav:
            value = next(iter(entry.values())) if isinstance(entry, dict) else entry
            out += leaves(value) if isinstance(value, list) else [value]
        return out

    in_nav = set(leaves(config["nav"])) - {"index.md"}
    linked = set(re.findall(r"\]\(docs/([\w.-]+\.md)\)", README.read_text()))
    assert in_nav <= linked, in_nav - linked
    assert all((ROOT / "docs" / page).is_file() for page in linked)


# What a reader of the repository cannot see: another tracker's numbers, a path on our machines.
UNSEEN = re.compile(r"\bissues? \d+|\bitems? \d|/work/|findings\.md|on this machine", re.IGNORECASE)


@pytest.mark.parametrize("page", pages(), ids=lambda p: p.name)
def test_no_page_refers_to_what_a_reader_cannot_see(page):
    found = [line for line in page.read_text().splitlines() if UNSEEN.search(line)]
    assert not found, found


# ```bash blocks' `forcetrack JOB ...` lines (continuations joined, comments dropped); a command
# with a placeholder (`--seed K`) stands for many and is not parsed.
BASH = re.compile(r"```bash\n(.*?)```", re.DOTALL)
PLACEHOLDERS = {"K", "JOB", "DIR", "NAME"}


def commands() -> list[tuple[str, list[str]]]:
    import shlex

    found = []
    for page in pages():
        for block in BASH.findall(page.read_text()):
            for line in block.replace("\\\n", " ").splitlines():
                if not line.startswith("forcetrack "):
                    continue
                words = shlex.split(line, comments=True)
                if not PLACEHOLDERS & set(words):
                    found.append((page.relative_to(ROOT).as_posix(), words[1:]))
    return found


def test_the_readme_shows_the_smoke_test_and_the_training():
    jobs = [argv[0] for page, argv in commands() if page == "README.md"]
    assert {"evaluate", "train"} <= set(jobs)
    assert any("tiny" in argv for page, argv in commands() if page == "README.md")


@pytest.mark.parametrize(
    ("page", "argv"), commands(), ids=lambda v: v if isinstance(v, str) else " ".join(v)[:40]
)
def test_documented_commands_parse(page, argv):
    from forcetrack.train.cli import build_parser

    args = build_parser().parse_args(argv)  # an unknown or renamed option exits here
    assert args.command == argv[0], page
