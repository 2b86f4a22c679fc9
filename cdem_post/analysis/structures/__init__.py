"""The structures of a run as numbers through time: horizons, the surface, faults, folds, grabens
and wedges (docs/STRUCTURE.md has the rules, their defaults and their validation).

Per increment, on the free elements present (lengths in metres, angles in degrees):

- **Horizons**: the top of layer L is the contour at L + ½ of the layer numbers painted on the
  element grid and smoothed by a Gaussian of one maximum radius r (:mod:`~cdem_post.analysis.fields`):
  an ordered polyline that follows overhangs and stops at voids, ordered left to right. Where a
  fault cuts it (within ``cut_r``·r of a fault trace) it is cut, so a faulted horizon is several
  pieces; pieces shorter than ``min_piece_r``·r are left out. The top of the highest layer is the
  surface. A run without layer numbers (all elements one layer) has no horizons.
- **Surface**: the top envelope of the free elements (:func:`cdem_post.shared.geometry.envelope`).
- **Faults**: :mod:`cdem_post.analysis.faults` finds traces in γmax since the reference (total) and
  over the last ``lag`` increments (incremental); an incremental trace that does not lie along a
  total one is a fault too (one that has just nucleated). Each is described by its top (where it
  reaches the surface: its upper end carried up its dip to the model's outline when it ends within
  ``surface_r``·r of it; a blind tip otherwise) and its lower tip (carried down to the base in the
  same way), length, dip (the length-weighted mean of the segments of the middle ``dip_middle`` of
  the trace, which lies on the middle of its zone; at the top and base: of the line fitted to its
  upper and lower ``end_fraction`` of length), the direction it dips towards, and its sense from
  the relative motion of its walls (the displacement sampled ``side_r``·r on the hanging-wall side
  minus the footwall side: down the dip is normal). Pieces of one fault that a crossing zone
  interrupts are joined. The slip is the walls' relative displacement beyond the zone. Throw and
  heave are the vertical and horizontal separation of each horizon it cuts, between the two
  cut-offs (the horizon pieces' ends on either side, extended by a line fitted over their last
  ``extrapolation_r``·r to the fault trace); the fault's ``throw_m`` and ``heave_m`` come from the
  horizons whose separation agrees with the walls' offset beside them (those of the largest throw,
  after a running median over three consecutive horizons, :func:`fault_throw`). Where none agrees
  or there are no horizons they are the walls' relative
  displacement (``throw_from`` says which). A fault is active when incremental γmax along it is
  localised (above the incremental field's localisation level).
- **Identity through time**: a fault at one increment is the same fault as one seen at one of the
  ``memory`` increments before when their traces overlap (a share of at least ``min_overlap`` of
  the points of either lie within ``track_r``·r of the other). Two faults that overlap one later
  trace merge into the older one; a fault that overlaps two later traces continues as the longer
  one, the other is new (``split_from``).
- **Folds, grabens, wedges**: the surface slope; for contraction the wedge (surface slope between
  the backstop and the deformation front plus the base's dip towards the backstop), the front (the
  foremost reverse fault's top), the thrusts (reverse faults dipping more than ``flat_dip_deg``
  towards the hinterland, the side material moved away from) and the mean spacing of their tops,
  and the backthrusts (the others); for extension the graben (the pair of normal faults dipping towards each other with
  the largest throw): its width between their tops and its depth (the lowest point of the top
  horizon between them, below that horizon at the two footwall cut-offs); per horizon the dip of
  its steepest limb (chords of ``limb_r``·r) and its structural relief (highest minus lowest point).

Steps, one module each (no file writing in any: the CLI and the exports write): ``image`` (the element
grid and the localisation field), ``faults`` (traces and their measures), ``horizons``, ``throw``,
``tracking``, ``regimes`` (folds, wedges, grabens), ``rules`` (the parameters) and ``measure`` (the
run through time and the tables).
"""

from cdem_post.analysis.structures.measure import FAULT_COLUMNS, Structure, structure, summary_table
from cdem_post.analysis.structures.regimes import wedge_angles
from cdem_post.analysis.structures.rules import FaultRules, StructureRules
from cdem_post.analysis.structures.throw import fault_throw

__all__ = ["StructureRules", "FaultRules", "Structure", "structure", "summary_table", "FAULT_COLUMNS", "fault_throw",
           "wedge_angles"]
