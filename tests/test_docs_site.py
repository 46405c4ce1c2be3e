"""The documentation site builds without a warning (``mkdocs build --strict``, also in ``make
test``), its API reference is rendered from the docstrings, and the env page shows the plant
keywords the env's docstring gets at import."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    out = tmp_path_factory.mktemp("site")
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "--site-dir", out]
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    result = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    return out


def test_the_env_page_is_the_env_docstring_with_its_plant_keywords(site):
    from forcetrack.envs import TwoLinkWallEnv
    from forcetrack.envs.config import PLANT_PARAMETERS

    page = (site / "environments" / "index.html").read_text()
    assert "<plant keywords>" not in page and "&lt;plant keywords&gt;" not in page
    for parameter in PLANT_PARAMETERS:  # filled in as document_plant_keywords does at import
        assert parameter.name in TwoLinkWallEnv.__doc__
        assert f"<code>{parameter.name}</code>" in page, parameter.name
    assert "Observation Space" in page and "Episode End" in page


def test_the_api_reference_and_the_result_figures_are_in_the_site(site):
    api = (site / "api" / "index.html").read_text()
    for name in ("ANNPFTICPolicy", "compute_metrics", "TwoLinkWallVectorEnv", "ReportTable"):
        assert name in api, name
    assert (site / "results" / "eval_wide" / "vs_stiffness.png").is_file()
    assert (site / "results" / "case1" / "contact_onset.png").is_file()
