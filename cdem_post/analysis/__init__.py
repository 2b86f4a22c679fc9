"""Analyses: functions of a run and increment indices that return arrays / DataFrames.

Each returns one row per element of the *current* increment; quantities that need a reference
are NaN for elements that did not exist, or were absent, at the reference.
"""

from cdem_post.analysis.displacement import displacement, resolve_reference
from cdem_post.analysis.strain import strain, strain_arrays
from cdem_post.analysis.stress import principal_stress, region_average_stress, stress
from cdem_post.analysis.structures import Structure, StructureRules, structure
from cdem_post.analysis.uplift import symmetric_limits, uplift

#: the per-element tables, by name (the CLI's analysis commands and cdem-post batch): each takes
#: (run, current, reference=..., lag=...) but stress, which needs no reference: (run, current)
TABLES = {"displacement": displacement, "strain": strain, "stress": stress, "uplift": uplift}
NEEDS_REFERENCE = {"displacement": True, "strain": True, "stress": False, "uplift": True}

__all__ = ["TABLES", "NEEDS_REFERENCE", "displacement", "resolve_reference", "strain", "strain_arrays", "stress", "principal_stress",
           "region_average_stress", "uplift", "symmetric_limits", "structure", "Structure", "StructureRules"]
