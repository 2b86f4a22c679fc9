"""cdem_post — post-processing of 2-D DEM runs of tectonic structures (cdem/cdem2D folders).

>>> import cdem_post
>>> run = cdem_post.open("sample_runs/normal-fault")      # doctest: +SKIP
>>> inc = run[-1]; inc.x, inc.y, inc.radius, inc.layer    # doctest: +SKIP

The names below load their modules on first use, so that ``import cdem_post.shared`` (the neutral
layer the engine uses) loads none of the post-processor's readers, store, runs or analyses.
"""

import cdem_post.shared.threads  # noqa: F401  (before any parallel kernel compiles)

from cdem_post.errors import CdemInputError, IdentityError
from cdem_post.shared.version import __version__

#: public name -> (module, attribute), imported on first use
_LAZY = {"open": ("cdem_post.run", "open_run"), "Run": ("cdem_post.run", "Run"),
         "Increment": ("cdem_post.run", "Increment"), "import_run": ("cdem_post.importer", "import_run")}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cdem_post' has no attribute {name!r}")


def show(*runs, **kw):
    """An interactive viewer of runs, inline in Jupyter (:func:`cdem_post.notebook.show`)."""
    from cdem_post.notebook import show as _show

    return _show(*runs, **kw)


def from_arrays(increments, parameters: dict | None = None):
    """A run from increments given as dicts of arrays (see :mod:`cdem_post.readers.memory`)."""
    from cdem_post.readers.memory import ArrayReader
    from cdem_post.run import Run

    return Run(ArrayReader(increments, parameters))


__all__ = ["open", "from_arrays", "import_run", "show", "Run", "Increment", "CdemInputError", "IdentityError",
           "__version__"]
