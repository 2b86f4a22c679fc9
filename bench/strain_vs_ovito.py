"""Strain: ours vs OVITO's AtomicStrainModifier on the same 2-D data, in one run.

Data: jittered square packings of 100,000 and 1,000,000 elements (spacing 100 m, radius 75 m, so
the cutoff 2 x max radius = 150 m holds 5-9 neighbours), under a known homogeneous deformation
F = [[1.1, 0.3], [-0.2, 0.9]]. OVITO gets a 2-D cell (is2D), the reference through a StaticSource
and the same cutoff. Both fit in the reference configuration; their Green-Lagrange tensors are
compared with each other and with the analytic one (they agree without noise). Also times ours
on cdem2D's FTB.txt (42,409 elements) when ../shared/data/FTB.txt is there.

    pip install -e ".[bench]"      # ovito from PyPI (large: ~760 MB with PySide6)
    python bench/strain_vs_ovito.py [--quick]     (--quick: 2,000 elements; ours alone when OVITO is absent)

What is timed is what a picture asks for: OVITO computing its default outputs (shear and volumetric
strain, no tensors), ours γmax and the dilatation (the light kernel) for the same elements — each
call on a fresh run, so nothing remembered answers. Both are then asked for the full tensors once
to compare them. Times are medians of 5 after a warm call, each side. Last line: ``speedup_vs_ovito:
X``, the smaller of the two sizes' ratios (OVITO time / ours; > 1 means faster).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import cdem_post  # noqa: E402
from cdem_post.analysis.strain import strain_arrays  # noqa: E402

F = np.array([[1.1, 0.3], [-0.2, 0.9]])
SPACING = 100.0
RADIUS = 75.0
CUTOFF = 2 * RADIUS


def packing(n: int, seed: int = 0):
    side = int(np.ceil(np.sqrt(n)))
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(side), np.arange(side))
    X = (gx.ravel()[:n] + rng.uniform(-0.25, 0.25, n)) * SPACING
    Y = (gy.ravel()[:n] + rng.uniform(-0.25, 0.25, n)) * SPACING
    x = F[0, 0] * X + F[0, 1] * Y
    y = F[1, 0] * X + F[1, 1] * Y
    return X, Y, x, y


def median_of(fn, repeat=5):
    """Median wall time of ``repeat`` calls (after one warm call) and the last result."""
    out = fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), out


def run_of(X, Y, x, y):
    n = X.size
    return cdem_post.from_arrays([dict(x=X, y=Y, radius=np.full(n, RADIUS), layer=np.ones(n, int)),
                                  dict(x=x, y=y, radius=np.full(n, RADIUS), layer=np.ones(n, int))])


def ours(X, Y, x, y, fields=("gamma_max", "dilatation")):
    """Time strain_arrays on a fresh in-memory run each call: pairing, masks, the fit, the flags and
    the ``fields`` asked for."""
    return median_of(lambda: strain_arrays(run_of(X, Y, x, y), 1, 0, frame="lagrangian", cutoff_m=CUTOFF,
                                           fields=fields)[2])


def ovito_pipeline(X, Y, x, y, tensors=False):
    from ovito.data import DataCollection
    from ovito.modifiers import AtomicStrainModifier
    from ovito.pipeline import Pipeline, StaticSource

    def collection(px, py):
        data = DataCollection()
        lo = min(px.min(), py.min()) - 1000.0
        size = max(px.max(), py.max()) - lo + 1000.0
        cell = data.create_cell([[size, 0, 0], [0, size, 0], [0, 0, 1.0]], pbc=(False, False, False))
        cell_matrix = cell[...]
        cell_matrix[:, 3] = (lo, lo, -0.5)
        cell.is2D = True
        particles = data.create_particles(count=px.size)
        particles.create_property("Position", data=np.column_stack([px, py, np.zeros(px.size)]))
        return data

    pipe = Pipeline(source=StaticSource(data=collection(x, y)))
    pipe.modifiers.append(AtomicStrainModifier(cutoff=CUTOFF, reference=StaticSource(data=collection(X, Y)),
                                               output_strain_tensors=tensors, select_invalid_particles=True))
    return pipe


def run_ovito(X, Y, x, y, repeat=5):
    """Median time of pipeline.compute() only (after one warm call): the data collections are built
    outside the timer, and a fresh pipeline per repeat keeps OVITO's cache from answering."""
    ovito_pipeline(X, Y, x, y).compute()
    times, out = [], None
    for _ in range(repeat):
        pipe = ovito_pipeline(X, Y, x, y)
        t = time.perf_counter()
        out = pipe.compute()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py runs, so "
                    "that the bench cannot rot")
    args = ap.parse_args(argv)
    try:
        import ovito  # noqa: F401
    except ImportError:
        if not args.quick:
            sys.exit("ovito is not installed: pip install -e '.[bench]'")
        X, Y, x, y = packing(2000)
        t_ours, _ = ours(X, Y, x, y)
        print(f"2,000 elements (gamma_max + dilatation): ours {t_ours:.4f} s (OVITO is not installed)")
        print("speedup_vs_ovito: not measured (no OVITO)")
        return
    analytic = 0.5 * (F.T @ F - np.eye(2))
    ratios = []
    sizes = (2000,) if args.quick else (100_000, 1_000_000)
    for n in sizes:
        X, Y, x, y = packing(n)
        t_ours, _ = ours(X, Y, x, y)
        t_ovito, _ = run_ovito(X, Y, x, y)
        # the full tensors, once, to compare
        res = strain_arrays(run_of(X, Y, x, y), 1, 0, frame="lagrangian", cutoff_m=CUTOFF)[2]
        data = ovito_pipeline(X, Y, x, y, tensors=True).compute()
        tensor = np.asarray(data.particles["Strain Tensor"])  # XX YY ZZ XY XZ YZ
        invalid = np.asarray(data.particles["Selection"]) != 0
        ok = res["valid"] & ~invalid
        diff = max(np.max(np.abs(tensor[ok, 0] - res["exx"][ok])), np.max(np.abs(tensor[ok, 1] - res["eyy"][ok])),
                   np.max(np.abs(tensor[ok, 3] - res["exy"][ok])))
        err = max(np.max(np.abs(res["exx"][ok] - analytic[0, 0])), np.max(np.abs(res["exy"][ok] - analytic[0, 1])))
        print(f"{n:>9,} elements (gamma_max + dilatation; OVITO's defaults): ours {t_ours:.4f} s, OVITO "
              f"{t_ovito:.4f} s, ratio {t_ovito / t_ours:.2f}; "
              f"compared {ok.sum():,} fits: max |ours - OVITO| = {diff:.2e}, max |ours - analytic| = {err:.2e}; "
              f"invalid: ours {(~res['valid']).sum()}, OVITO {invalid.sum()}")
        ratios.append(t_ovito / t_ours)
    ftb = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "FTB.txt")
    if os.path.exists(ftb) and not args.quick:
        table = cdem_post.open(ftb, use_store=False)
        frames = [dict(zip(("x", "y", "radius", "layer"), table[k].arrays[:4])) for k in (0, 1)]
        t, res = median_of(lambda: strain_arrays(cdem_post.from_arrays(frames), 1, 0)[2])
        print(f"FTB.txt ({len(table[1]):,} elements, Eulerian, every quantity): ours {t:.4f} s, "
              f"{int((~res['well_conditioned']).sum())} fits flagged")
    t_full, _ = ours(*packing(sizes[-1]), fields=None)
    print(f"the full table (every quantity, 20 columns) at {sizes[-1]:,} elements: ours {t_full:.4f} s")
    print(f"speedup_vs_ovito: {min(ratios):.2f}")


if __name__ == "__main__":
    main()
