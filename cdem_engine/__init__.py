"""cdem_engine — writes cdem2D-style run folders (docs/FORMAT.md).

:mod:`cdem_post.shared.runfolder` is the reference writer of the run-folder format;
:mod:`cdem_engine.synthetic` makes kinematic (non-DEM) runs of known deformation.
"""

from cdem_post.shared.version import __version__  # noqa: F401  (the toolkit's one version)
