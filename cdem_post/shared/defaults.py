"""The post-processor's defaults and lists that several of its faces state (the command-line options,
the API's keyword defaults, batch work): one place each, light to import (the CLI parses its options
before it loads any analysis).
"""

#: increments back for an incremental reference (``--reference incremental``, ``reference="incremental"``)
DEFAULT_LAG = 5
#: a strain fit with a larger condition number (of its neighbours' offsets) is flagged ill-conditioned
DEFAULT_MAX_CONDITION = 50.0
#: the per-element tables (the analysis commands, ``cdem-post batch``): what each gives, and whether it
#: is measured against a reference increment (:data:`cdem_post.analysis.TABLES` has their functions)
TABLES = {
    "displacement": ("element displacement since a reference (m)", True),
    "strain": ("finite strain by least squares over neighbours", True),
    "stress": ("principal stresses from the stress columns (Pa)", False),
    "uplift": ("uplift/subsidence: total vertical displacement (m)", True),
}
