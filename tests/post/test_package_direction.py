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


#: the post-processor's layers, lowest first: a module imports only from its own layer or the ones below
#: (ARCHITECTURE.md draws them). The package face (cdem_post/__init__.py) stands above them all.
LAYERS = [
    ("neutral", ("cdem_post.errors", "cdem_post.shared")),
    ("data", ("cdem_post.readers", "cdem_post.store")),
    ("run", ("cdem_post.run", "cdem_post.importer")),
    ("analysis", ("cdem_post.analysis",)),
    ("rendering", ("cdem_post.render",)),
    ("outputs", ("cdem_post.export", "cdem_post.watch", "cdem_post.summary", "cdem_post.report", "cdem_post.batch",
                 "cdem_post.ensembles", "cdem_post.seismic")),
    ("pages", ("cdem_post.serve", "cdem_post.notebook", "cdem_post.view")),
    ("commands", ("cdem_post.cli",)),
]


def _layer_of(module: str) -> int | None:
    for k, (_, prefixes) in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return k
    return None


def _imports(path):
    """Every cdem_post module a source file imports, at any depth of a function: (line, module)."""
    import ast

    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:  # `from cdem_post import store` imports cdem_post.store
                yield node.lineno, node.module + "." + alias.name if node.module == "cdem_post" else node.module


def test_the_post_processor_imports_only_downwards():
    import pathlib

    import cdem_post

    root = pathlib.Path(cdem_post.__file__).parent
    upwards, unplaced = [], []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root.parent).with_suffix("")
        module = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        if module == "cdem_post":
            continue  # the package face: its names load any layer, lazily
        own = _layer_of(module)
        if own is None:
            unplaced.append(module)
            continue
        for line, target in _imports(path):
            if not target.startswith("cdem_post"):
                continue
            theirs = _layer_of(target)
            if target == "cdem_post" or (theirs is not None and theirs > own):
                upwards.append(f"{module} ({LAYERS[own][0]}) line {line} imports {target}"
                               f" ({LAYERS[theirs][0] if theirs is not None else 'the package face'})")
    assert not unplaced, f"modules in no layer (add them to LAYERS and ARCHITECTURE.md): {unplaced}"
    assert not upwards, upwards


def test_analyses_write_no_files():
    """The analyses return data; the CLI and the exports write it."""
    import pathlib
    import re

    import cdem_post

    root = pathlib.Path(cdem_post.__file__).parent / "analysis"
    writes = re.compile(r"atomic_write|write_csv|\.to_csv\(|savefig|open\([^)]*['\"][wa]b?['\"]|os\.makedirs")
    found = [f"{p.name}:{no}" for p in root.rglob("*.py")
             for no, line in enumerate(p.read_text().splitlines(), 1) if writes.search(line)]
    assert not found, found
