"""cdem_post — post-processing of 2-D DEM runs of tectonic structures (cdem/cdem2D folders).

>>> import cdem_post
>>> run = cdem_post.open("sample_runs/normal-fault")      # doctest: +SKIP
>>> inc = run[-1]; inc.x, inc.y, inc.radius, inc.layer    # doctest: +SKIP

The names below load their modules on first use, so that ``import cdem_post.shared`` (the neutral
layer the engine uses) loads none of the post-processor's readers, store, runs or analyses.
"""

import sys

import cdem_post.shared.threads  # noqa: F401  (before any parallel kernel compiles)

from cdem_post.errors import CdemInputError, IdentityError
from cdem_post.shared.version import __version__

#: public name -> (module, attribute), imported on first use (``show``: an interactive viewer of runs,
#: inline in Jupyter, :func:`cdem_post.notebook.show`; ``ensemble`` and ``compare_ensembles``: an ensemble over
#: packing seeds measured, two compared, :mod:`cdem_post.ensembles`)
_LAZY = {"open": ("cdem_post.run", "open_run"), "Run": ("cdem_post.run", "Run"),
         "Increment": ("cdem_post.run", "Increment"), "import_run": ("cdem_post.importer", "import_run"),
         "show": ("cdem_post.notebook", "show"), "ensemble": ("cdem_post.ensembles", "ensemble"),
         "compare_ensembles": ("cdem_post.ensembles", "compare_ensembles")}


def _load(module: str, attr: str):
    import importlib

    return getattr(importlib.import_module(module), attr)


def __getattr__(name):
    if name in _LAZY:
        value = _load(*_LAZY[name])
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cdem_post' has no attribute {name!r}")


def from_arrays(increments, parameters: dict | None = None):
    """A run from increments given as dicts of arrays (see :mod:`cdem_post.readers.memory`)."""
    from cdem_post.readers.memory import ArrayReader
    from cdem_post.run import Run

    return Run(ArrayReader(increments, parameters))


def register_displays(shell=None) -> bool:
    """Jupyter's rich displays of a Run and an Increment (:func:`cdem_post.notebook.run_html`,
    :func:`~cdem_post.notebook.increment_html`), registered with IPython's HTML formatter by type name:
    the run module knows nothing of notebooks, and nothing of the notebook side loads before a run is
    displayed. Done on ``import cdem_post`` inside IPython; returns whether a shell took them."""
    if shell is None:
        ipython = sys.modules.get("IPython")
        shell = ipython.get_ipython() if ipython is not None else None
    if shell is None:
        return False
    html = shell.display_formatter.formatters["text/html"]
    for type_name, function in (("Run", "run_html"), ("Increment", "increment_html")):
        html.for_type_by_name("cdem_post.run", type_name, _notebook_html(function))
    return True


def _notebook_html(function: str):
    return lambda value: _load("cdem_post.notebook", function)(value)


register_displays()

__all__ = ["open", "from_arrays", "import_run", "show", "ensemble", "compare_ensembles", "Run", "Increment", "CdemInputError", "IdentityError",
           "__version__"]
