"""cdem_post — post-processing of 2-D DEM runs of tectonic structures (cdem/cdem2D folders).

>>> import cdem_post
>>> run = cdem_post.open("sample_runs/normal-fault")      # doctest: +SKIP
>>> inc = run[-1]; inc.x, inc.y, inc.radius, inc.layer    # doctest: +SKIP
"""

import cdem_post.shared.threads  # noqa: F401  (before any parallel kernel compiles)

from cdem_post.errors import CdemInputError, IdentityError
from cdem_post.importer import import_run
from cdem_post.run import Increment, Run, open_run as open
from cdem_post.shared.version import __version__


def show(*runs, **kw):
    """An interactive viewer of runs, inline in Jupyter (:func:`cdem_post.notebook.show`)."""
    from cdem_post.notebook import show as _show

    return _show(*runs, **kw)


def from_arrays(increments, parameters: dict | None = None) -> Run:
    """A run from increments given as dicts of arrays (see :mod:`cdem_post.readers.memory`)."""
    from cdem_post.readers.memory import ArrayReader

    return Run(ArrayReader(increments, parameters))


__all__ = ["open", "from_arrays", "import_run", "show", "Run", "Increment", "CdemInputError", "IdentityError",
           "__version__"]
