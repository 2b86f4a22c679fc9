"""Analyses: functions of a run and increment indices that return arrays / DataFrames.

Each returns one row per element of the *current* increment; quantities that need a reference
are NaN for elements that did not exist, or were absent, at the reference.
"""

from cdem_post.analysis.displacement import displacement, resolve_reference
from cdem_post.analysis.strain import strain, strain_arrays
from cdem_post.analysis.stress import principal_stress, region_average_stress, stress
from cdem_post.analysis.structures import Structure, StructureRules, structure
from cdem_post.analysis.uplift import symmetric_limits, uplift
from cdem_post.shared import defaults

#: the per-element tables' functions, by name (:data:`cdem_post.shared.defaults.TABLES`): each takes
#: (run, current, reference=..., lag=...), or (run, current) where it needs no reference (stress)
TABLES = {name: globals()[name] for name in defaults.TABLES}
NEEDS_REFERENCE = {name: reference for name, (_, reference) in defaults.TABLES.items()}


def kernels_compiled() -> bool:
    """Whether numba's disk cache holds the strain kernel, which nearly every analysis uses (the structures'
    included): where it does not (a fresh install), a batch or an ensemble runs its first task in its own
    process before its workers start (:mod:`cdem_post.shared.cluster` says why)."""
    from cdem_post.analysis.strain import _strain_kernel
    from cdem_post.shared.cluster import compiled_on_disk

    return compiled_on_disk(_strain_kernel)


__all__ = ["TABLES", "NEEDS_REFERENCE", "kernels_compiled", "displacement", "resolve_reference", "strain", "strain_arrays", "stress", "principal_stress",
           "region_average_stress", "uplift", "symmetric_limits", "structure", "Structure", "StructureRules"]
