"""The post-processor reads any cdem2D folder without the engine: it never imports cdem_engine."""

from __future__ import annotations

import subprocess
import sys


def test_no_cdem_post_module_imports_the_engine():
    code = (
        "import importlib, pkgutil, sys, cdem_post\n"
        "for m in pkgutil.walk_packages(cdem_post.__path__, 'cdem_post.'):\n"
        "    if m.name.endswith('.view'):\n"
        "        continue  # the interactive viewer needs a display backend; checked below by source\n"
        "    importlib.import_module(m.name)\n"
        "bad = sorted(k for k in sys.modules if k.split('.')[0] == 'cdem_engine')\n"
        "assert not bad, bad\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]


def test_no_cdem_post_source_names_the_engine_in_an_import():
    import pathlib

    import cdem_post

    root = pathlib.Path(cdem_post.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        for no, line in enumerate(path.read_text().splitlines(), 1):
            text = line.strip()
            if (text.startswith("import cdem_engine") or text.startswith("from cdem_engine")):
                offenders.append(f"{path.relative_to(root)}:{no}")
    assert not offenders


def test_the_engine_takes_only_the_neutral_layer():
    """Every cdem_engine module imports from cdem_post only cdem_post.shared and cdem_post.errors (in its
    source, at any depth of a function), and ``import cdem_engine`` with every engine module loads none
    of the post-processor's readers, store, runs or analyses."""
    import pathlib
    import re

    import cdem_engine

    root = pathlib.Path(cdem_engine.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        for no, line in enumerate(path.read_text().splitlines(), 1):
            m = re.match(r"\s*(?:from|import)\s+(cdem_post[\w.]*)", line)
            if m and not (m.group(1) in ("cdem_post.errors", "cdem_post.shared")
                          or m.group(1).startswith("cdem_post.shared.")):
                offenders.append(f"{path.relative_to(root)}:{no}: {line.strip()}")
    assert not offenders, offenders
    code = (
        "import importlib, pkgutil, sys, cdem_engine\n"
        "for m in pkgutil.walk_packages(cdem_engine.__path__, 'cdem_engine.'):\n"
        "    importlib.import_module(m.name)\n"
        "bad = sorted(k for k in sys.modules if k.startswith(('cdem_post.readers', 'cdem_post.store', 'cdem_post.run',"
        " 'cdem_post.analysis', 'cdem_post.importer', 'cdem_post.render', 'cdem_post.serve')))\n"
        "assert not bad, bad\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
