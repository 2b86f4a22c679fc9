"""cdem_engine — writes cdem2D-style run folders (docs/FORMAT.md).

:mod:`cdem_engine.writers` is the reference writer of the run-folder format;
:mod:`cdem_engine.synthetic` makes kinematic (non-DEM) runs of known deformation.
"""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("cdem-toolkit")
except PackageNotFoundError:
    __version__ = "0.0.0+unknown"
