"""The documentation: the site builds strictly (no broken link, no bad docstring), every public name it
documents has a docstring, and the one version source is what the metadata, the CLIs, CITATION.cff
and CHANGELOG.md say."""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys

import pytest

import cdem_post
from tests.conftest import REPO


def _documented() -> list[str]:
    names = []
    for page in sorted((REPO / "docs" / "api").glob("*.md")):
        names += re.findall(r"^::: ([\w.]+)", page.read_text(), flags=re.M)
    return names


def _resolve(dotted: str):
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


def test_every_documented_and_public_name_has_a_docstring():
    import cdem_post.analysis

    names = _documented() + [f"cdem_post.{n}" for n in cdem_post.__all__ if n != "__version__"] + \
        [f"cdem_post.analysis.{n}" for n in cdem_post.analysis.__all__]
    assert len(_documented()) > 40
    missing = [n for n in names if not (getattr(_resolve(n), "__doc__", None) or "").strip()]
    assert not missing, f"public names without a docstring: {missing}"


def test_the_site_builds_strictly(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "CDEM_DOCS_EXECUTE": "false"}
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                         cwd=REPO, capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    index = (tmp_path / "site" / "index.html").read_text()
    assert f"cdem toolkit {cdem_post.__version__}" in index
    engine = (tmp_path / "site" / "api" / "engine" / "index.html").read_text()
    assert "unit_scaling" in engine and "fault_dip" in engine  # the runtime keys' table, from the engine's schema
    assert (tmp_path / "site" / "tutorials" / "04-measure-the-structures" / "index.html").exists()


def test_one_version_everywhere():
    from importlib.metadata import version

    v = cdem_post.__version__
    assert version("cdem-toolkit") == v
    assert re.search(r"^version: (\S+)$", (REPO / "CITATION.cff").read_text(), flags=re.M).group(1) == v
    assert re.search(r"^## (\S+) ", (REPO / "CHANGELOG.md").read_text(), flags=re.M).group(1) == v
    for tool in ("cdem_post.cli", "cdem_engine.cli"):
        out = subprocess.run([sys.executable, "-m", tool, "--version"], capture_output=True, text=True)
        assert out.stdout.split()[-1] == v
    assert "MIT License" in (REPO / "LICENSE").read_text()
