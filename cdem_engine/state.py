"""The engine's state: one declaration of the per-element and per-contact fields (HOOMD-blue's
``State``), which owns their allocation, the appending of rows (sedimentation), the removal of
elements (erosion, elements lost from the model, removed walls), the neighbour list's rebuild,
the checkpoint's arrays and the groups of arrays the kernels take.

Every element has an identity, the row it has in the run's files (``ident``): elements are only ever
appended, never deleted (a removed element keeps its identity with radius 0 and ``active`` False).
In memory the rows are *renumbered* at each rebuild of the neighbour list by :meth:`State.rebuild`
into Morton order of the neighbour cells, so that neighbours lie close in memory (a model packed at
random runs three times faster at 120,000 elements); :meth:`State.by_identity` gives a field in
identity order, as the files and the checkpoint's readers see it. Units: metres, seconds, newtons
per metre of thickness, kilograms per metre, pascals.

The kernels take the arrays in two numba structrefs (:mod:`cdem_engine.records`), :class:`Elements`
and :class:`Contacts`: fields by name, a handful of arguments instead of thirty.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdem_engine.records import record_type
from cdem_post.shared.cells import morton_order


@dataclass(frozen=True)
class Field:
    """A per-element array: its dtype, the value of a new row, and what it is."""

    dtype: type
    new: object  # the value of an appended (free) row; None: the caller gives it
    doc: str


#: the per-element fields; all but ``weak`` and ``ident`` are the kernels' :class:`Elements`
ELEMENT_FIELDS: dict[str, Field] = {
    "x": Field(np.float64, None, "centre x (m)"),
    "y": Field(np.float64, None, "centre y (m), up positive"),
    "vx": Field(np.float64, 0.0, "velocity x (m/s)"),
    "vy": Field(np.float64, 0.0, "velocity y (m/s)"),
    "fx": Field(np.float64, 0.0, "contact force x (N/m)"),
    "fy": Field(np.float64, 0.0, "contact force y (N/m)"),
    "fx_ext": Field(np.float64, 0.0, "external force x (N/m): confining pressure, overburden"),
    "fy_ext": Field(np.float64, 0.0, "external force y (N/m)"),
    "radius": Field(np.float64, None, "radius (m); 0 once removed"),
    "inv_mass": Field(np.float64, None, "1 / mass (per m of thickness, 1/kg); 0 for walls"),
    "wall": Field(np.bool_, False, "a wall element"),
    "active": Field(np.bool_, True, "present (False once eroded, lost or a removed wall)"),
    "group": Field(np.int32, -1, "the wall group (-1: a free element)"),
    "wall_row": Field(np.int8, 0, "an element of a smooth wall row: ROW_PIECE, + ROW_FIRST / ROW_LAST at its ends "
                      "(0: a disk; kernels module docstring)"),
    "layer": Field(np.int64, None, "layer number (0: walls)"),
    "mu_scale": Field(np.float64, 1.0, "friction factor (weak interval, layered friction)"),
    "viscous": Field(np.bool_, False, "in the viscous interval: its pairs carry the viscous law, no drag"),
    "strength_scale": Field(np.float64, 1.0, "cohesion or breaking-strain factor"),
    "x_ref": Field(np.float64, None, "x at the last neighbour build (m)"),
    "y_ref": Field(np.float64, None, "y at the last neighbour build (m)"),
    "sxx": Field(np.float64, 0.0, "element stress xx (Pa, compression positive)"),
    "syy": Field(np.float64, 0.0, "element stress yy (Pa)"),
    "sxy": Field(np.float64, 0.0, "element stress xy (Pa)"),
    "weak": Field(np.bool_, False, "in the weak interval"),
    "ident": Field(np.int64, None, "the element's identity: its row in the run's files"),
}
KERNEL_ELEMENTS = tuple(name for name in ELEMENT_FIELDS if name not in ("weak", "ident"))
MOTION_FIELDS = ("x", "y", "vx", "vy")  # double-buffered in a step (State.other_elements)
#: per-contact fields, each element's slots of neighbours: the Verlet list (-1 pads), its length,
#: the tangential spring displacement (m) and the contact flags. The list is rebuilt into a spare
#: set of the same arrays (attribute names with a ``2``); inside a run of steps the two swap at each rebuild,
#: and the list is copied back at its end when it is in the spare.
CONTACT_FIELDS: dict[str, tuple[type, object, bool]] = {  # dtype, fill, one slot per neighbour (n, K)
    "nb": (np.int32, -1, True),
    "nbn": (np.int32, 0, False),
    "xs": (np.float64, 0.0, True),
    "flags": (np.int8, 0, True),
}
_OLD_NAMES = {"fx_ext": "ex", "fy_ext": "ey"}  # in checkpoints written by 0.2.0


ElementsType, Elements = record_type("Elements", KERNEL_ELEMENTS,
                                    "The per-element arrays the kernels take (KERNEL_ELEMENTS, by name).", __name__)
ContactsType, Contacts = record_type("Contacts", CONTACT_FIELDS, "A Verlet list with its history (CONTACT_FIELDS).",
                                    __name__)


SLOT_SLACK = 2  # contact slots kept beyond the longest row when the list is fitted (State.fit)
MIN_SLOTS = 4


class State:
    """The per-element and per-contact arrays of a model (module docstring); fields are attributes."""

    def __init__(self, columns: dict[str, np.ndarray], K: int, margin: float, renumber: bool = True):
        """``columns``: the element fields without a new-row value (others may be given too), rows in
        identity order; ``K``: contact slots per element to start with; ``margin``: the Verlet skin (m),
        how far apart a pair is still listed; ``renumber``: Morton order at each :meth:`rebuild`."""
        n = len(columns["x"])
        self.margin = margin
        self.renumbering = renumber
        for name, f in ELEMENT_FIELDS.items():
            if name in columns:
                setattr(self, name, np.asarray(columns[name], dtype=f.dtype))
            elif name == "ident":
                self.ident = np.arange(n, dtype=f.dtype)
            elif name in ("x_ref", "y_ref"):
                setattr(self, name, np.array(columns[name[0]], dtype=f.dtype))
            elif f.new is None:
                raise ValueError(f"the state needs the column {name!r}")
            else:
                setattr(self, name, np.full(n, f.new, dtype=f.dtype))
        self.K = K
        self._allocate_contacts(n, K)
        self._other = None
        #: what the list's partial rebuilds hold back of the margin (m; 0 after a whole rebuild): one float that
        #: :func:`cdem_engine.kernels.run_steps` reads and sets (its ``_rebuild`` says why)
        self.slack = np.zeros(1)

    @property
    def n(self) -> int:
        return self.x.size

    @property
    def free(self) -> np.ndarray:
        """Free (not wall) elements that are present."""
        return ~self.wall & self.active

    def _allocate_contacts(self, n: int, K: int) -> None:
        for name, (dtype, fill, slots) in CONTACT_FIELDS.items():
            shape = (n, K) if slots else n
            setattr(self, name, np.full(shape, fill, dtype))
            setattr(self, name + "2", np.full(shape, fill, dtype))

    def elements(self) -> Elements:
        return Elements(*(getattr(self, name) for name in KERNEL_ELEMENTS))

    def other_elements(self) -> Elements:
        """:meth:`elements` with the other half of the double buffer of x, y, vx, vy that a step writes
        its new positions and velocities into (:func:`cdem_engine.kernels.run_steps`; what it holds
        between calls means nothing)."""
        if self._other is None or self._other["x"].size != self.n:
            self._other = {name: np.empty(self.n) for name in MOTION_FIELDS}
        return Elements(*(self._other[name] if name in MOTION_FIELDS else getattr(self, name)
                          for name in KERNEL_ELEMENTS))

    def contacts(self) -> Contacts:
        """The contact list."""
        return Contacts(*(getattr(self, name) for name in CONTACT_FIELDS))

    def spare(self) -> Contacts:
        """The arrays a rebuild writes the new list into."""
        return Contacts(*(getattr(self, name + "2") for name in CONTACT_FIELDS))

    def rebuild(self, renumber: bool = True) -> None:
        """Renumber the rows (when renumbering, unless ``renumber`` is false) and rebuild the Verlet list now
        (pairs within the margin of touching), widening the slots when needed; every pair's history is
        carried over."""
        from cdem_engine.kernels import rebuild_list

        if self.renumbering and renumber:
            self.renumber()
        while (most := rebuild_list(self.elements(), self.contacts(), self.spare(), self.margin, self.slack)) > self.K:
            self.grow(int(most) + 4)
        if renumber:
            self.fit(int(most))

    def fit(self, most: int) -> None:
        """Narrow the contact slots to ``most`` (the longest row) + SLOT_SLACK, at least MIN_SLOTS, keeping every
        contact. The kernels stream every slot of a row, listed or not: at 135,588 elements, 11 slots instead of
        16 ran 1.24 times as fast. A row that outgrows them inside the steps widens them again (the run's
        overflow path). No result depends on the width."""
        K = max(most + SLOT_SLACK, MIN_SLOTS)
        if K >= self.K:
            return
        for name, (_, fill, slots) in CONTACT_FIELDS.items():
            if slots:
                setattr(self, name, np.ascontiguousarray(getattr(self, name)[:, :K]))
                setattr(self, name + "2", np.full((self.n, K), fill, getattr(self, name).dtype))
        self.K = K

    def renumber(self) -> None:
        """Put the rows in Morton order of cells of the largest diameter (present elements first, then the
        absent ones; not of the skin, which does not change a result); the contact list is renumbered with
        them (the next build carries its history over). No change when the rows are in that order already."""
        present = self.active & (self.radius > 0)
        cell = 2.0 * float(self.radius[present].max(initial=0.0))
        x = np.where(present, self.x, np.nan)
        order = morton_order(x, self.y, cell if cell > 0 else 1.0)
        if np.array_equal(order, np.arange(self.n)):
            return
        for name in ELEMENT_FIELDS:
            setattr(self, name, getattr(self, name)[order])
        new_row = np.empty(self.n, np.int32)
        new_row[order] = np.arange(self.n, dtype=np.int32)
        for name in CONTACT_FIELDS:
            setattr(self, name, getattr(self, name)[order])
        self.nb = np.where(self.nb >= 0, new_row[np.maximum(self.nb, 0)], -1).astype(np.int32)

    def by_identity(self, values: np.ndarray) -> np.ndarray:
        """A per-row array (a field, or one computed from fields) in identity order (the files' rows)."""
        out = np.empty_like(values)
        out[self.ident] = values
        return out

    def rows_of(self, identities) -> np.ndarray:
        """The rows in memory now of elements given by identity (the tests follow elements across rebuilds)."""
        row = np.empty(self.n, np.int64)
        row[self.ident] = np.arange(self.n)
        return row[identities]

    def grow(self, K: int) -> None:
        """Widen the contact slots to ``K``, keeping every element's contacts."""
        old = {name: getattr(self, name) for name in CONTACT_FIELDS}
        k0 = self.K
        self.K = K
        self._allocate_contacts(self.n, K)
        for name, (_, _, slots) in CONTACT_FIELDS.items():
            if slots:
                getattr(self, name)[:, :k0] = old[name]
            else:
                getattr(self, name)[:] = old[name]

    def append(self, **columns) -> None:
        """New free elements as rows at the end (``x``, ``y``, ``radius``, ``layer``, ``inv_mass`` given;
        the other fields their new-row values); the contacts of the existing rows are kept and the
        neighbour-build positions reset to the current ones (the caller rebuilds the list)."""
        n_new = len(columns["x"])
        m = self.n
        for name, f in ELEMENT_FIELDS.items():
            if name in ("x_ref", "y_ref"):
                continue
            if name == "ident":
                add = np.arange(m, m + n_new)
            else:
                add = columns[name] if name in columns else np.full(n_new, f.new, dtype=f.dtype)
            setattr(self, name, np.concatenate([getattr(self, name), np.asarray(add, dtype=f.dtype)]))
        self.x_ref = self.x.copy()
        self.y_ref = self.y.copy()
        old = {name: getattr(self, name) for name in CONTACT_FIELDS}
        self._allocate_contacts(self.n, self.K)
        for name in CONTACT_FIELDS:
            getattr(self, name)[:m] = old[name]

    def remove(self, mask) -> int:
        """Make elements absent (eroded, lost, a removed wall): inactive, radius 0, at rest; the row
        stays. Returns how many."""
        self.active[mask] = False
        self.radius[mask] = 0.0
        self.vx[mask] = self.vy[mask] = 0.0
        return int(np.count_nonzero(mask))

    # -- checkpoints ----------------------------------------------------------------------------
    def arrays(self) -> dict[str, np.ndarray]:
        """What a checkpoint holds: every element field and the contact list."""
        return {name: getattr(self, name) for name in (*ELEMENT_FIELDS, *CONTACT_FIELDS)}

    def load(self, arrays) -> None:
        """Take the arrays a checkpoint's :meth:`arrays` gave (the rebuild buffers made anew)."""
        for name in (*ELEMENT_FIELDS, *CONTACT_FIELDS):
            key = name if name in arrays else _OLD_NAMES.get(name, name)
            if key == "ident" and key not in arrays:  # a checkpoint from before renumbering
                self.ident = np.arange(len(arrays["x"]), dtype=np.int64)
                continue
            if key == "wall_row" and key not in arrays:  # a checkpoint from before smooth rows: disks
                self.wall_row = np.zeros(len(arrays["x"]), np.int8)
                continue
            if key == "viscous" and key not in arrays:  # a checkpoint from before viscous intervals
                self.viscous = np.zeros(len(arrays["x"]), np.bool_)
                continue
            setattr(self, name, np.array(arrays[key]))
        self.K = self.nb.shape[1]
        for name, (_, fill, _) in CONTACT_FIELDS.items():
            setattr(self, name + "2", np.full_like(getattr(self, name), fill))
        from cdem_engine.kernels import PARTIAL_SLACK

        # the list and x_ref as the run left them, after partial rebuilds or not: the most the slack can be
        self.slack = np.array([PARTIAL_SLACK * self.margin])
