"""The engine's kernels compiled in one process on a cold numba cache, before parallel processes need them.

Processes that compile the same cached numba functions at once can write cache entries that do not fit
together, and a process that loads them dies of a segmentation fault (numba issues #4807 and #10128).
On a fresh install the first ``cdem-engine sweep --workers 2`` (or ``ensemble``) started its workers, and
each compiled the engine; the test suite on a fresh clone lost four engine runs to it. So, where numba's
disk cache lacks the engine's step kernels, :func:`compile_kernels_once` first runs a small model (the
packing, the steps with their partial and whole rebuilds of the list, the stress) in one process of its
own, with the report of it for the post-processor's kernels when asked; the workers then load what it
wrote. A variant with kernels the small model does not use (another contact law, a viscous interval)
still compiles those in its workers.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

from cdem_post.shared.cluster import compiled_on_disk

#: the small model: the default scenario (normal fault), 3 x 1.5 units, 45 s with its stress
SMALL_RUN = ("width=3", "height=1.5", "unit_scaling=100", "total_time=45", "equilibration_time=15",
             "display_interval=2", "calculate_stress=true")


def kernels_compiled() -> bool:
    """Whether numba's disk cache holds the engine's step and list kernels (for the source as it is now)."""
    from cdem_engine import kernels

    return compiled_on_disk(kernels.forces_kick_drift, kernels.build_neighbours, kernels.contact_forces)


def compile_kernels_once(report: bool = False, say: bool = False) -> bool:
    """On a cold cache, compile the engine's kernels in one process: the small model run in a process of its
    own (its assembly packed in a temporary cache, so the user's cache gets no tiny packing), and with
    ``report`` its ``cdem-post report``. Returns whether it ran; where a run fails, the workers compile
    as they would have (nothing is raised: it only saves them the race). ``say``: a line on stderr first."""
    if kernels_compiled():
        return False
    if say:
        print("compiling the engine's kernels once, in one process (a cold numba cache: about a minute) ...",
              file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory(prefix="cdem-compile-") as tmp:
        env = dict(os.environ, CDEM_CACHE_DIR=os.path.join(tmp, "cache"), MPLBACKEND="Agg")
        run = os.path.join(tmp, "run")
        sets = [a for s in SMALL_RUN for a in ("--set", s)]
        commands = [["-m", "cdem_engine.cli", "run", "--out", run, "--no-progress", *sets]]
        if report:
            commands.append(["-m", "cdem_post.cli", "report", run, "--out", os.path.join(tmp, "report")])
        for args in commands:
            subprocess.run([sys.executable, *args], env=env, cwd=tmp, capture_output=True, check=False)
    return True
