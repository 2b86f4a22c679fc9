"""Engine cache: how much of the rate per element that large models lose is their size alone.

``bench/engine_scale.py`` compares models of one set-up at 10k, 40k and 130k elements; their physics
differs a little (a wider box rebounds otherwise, its walls are a smaller share). Here the physics is
the same: its 10k model after the rebound (3,000 steps), and that model tiled 13 times side by side
(135k elements, every tile the same elements with the same velocities and contact history),
renumbered in Morton order and its list rebuilt, as the engine does. Each element of the tiled model
then has the neighbours, forces and motion of its twin in the 10k one, and only the size differs:
what the working set does in this machine's caches (about 260 bytes an element: 2.7 MB at 10k, 35 MB
at 135k, against 1 MB of L2 per core and 32 MB of shared L3 here).

Both are advanced side by side (``kernels.run_steps``, in turns of 100 steps, each turn in the other
order) on 2 threads and then on 1. Prints each rate, the tiled model's over the 10k model's on each
thread count, and the speed-up of 2 threads over 1 at each size (above 2: the working set fits the two
cores' caches better than one core's). Last line ``tiled_rate_ratio_vs_10k: X`` (2 threads): what the
size alone costs, to set beside ``rate_ratio_130k_vs_10k``.

    python bench/engine_cache.py [--steps 2000] [--quick]
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))

import cdem_post.shared.threads  # noqa: E402,F401

TILES = 13
SETTLE_STEPS = 3000


def tiled(state, tiles: int):
    """``state`` repeated ``tiles`` times side by side (each tile shifted by the model's width and two
    diameters), its contact history carried over, renumbered and its list rebuilt."""
    from cdem_engine.state import CONTACT_FIELDS, ELEMENT_FIELDS, State

    shift = float(np.ptp(state.x) + 4.0 * state.radius.max())
    columns = {name: np.concatenate([getattr(state, name) + k * shift if name in ("x", "x_ref") else getattr(state, name)
                                     for k in range(tiles)]) for name in ELEMENT_FIELDS}
    columns["ident"] = np.concatenate([state.ident + k * state.n for k in range(tiles)])
    out = State(columns, state.K, state.margin)
    n = state.n
    out.nb = np.concatenate([np.where(state.nb >= 0, state.nb + k * n, -1) for k in range(tiles)]).astype(np.int32)
    for name in CONTACT_FIELDS:
        if name != "nb":
            setattr(out, name, np.concatenate([getattr(state, name)] * tiles))
    out.rebuild()  # Morton order and the Newton blocks of its own size, the history carried over
    return out


def side_by_side(models: dict, steps: int, chunk: int) -> dict[str, float]:
    """Element-steps per second of each model over ``steps`` steps in turns of ``chunk``."""
    from cdem_engine import kernels

    spent = dict.fromkeys(models, 0.0)
    tags = list(models)
    for k in range(0, steps, chunk):
        for tag in (tags if (k // chunk) % 2 == 0 else tags[::-1]):
            s, sim = models[tag]
            d = sim.derived
            walls = sim.walls(*sim.group_velocities(True), forces=False, spin=0.0)
            motion = (d.damping_ns_per_m, 0.0, -sim.params.gravity, d.dt_s)
            t = time.perf_counter()
            done, over, _ = kernels.run_steps(min(chunk, steps - k), False, s.elements(), s.other_elements(), s.contacts(),
                                              s.spare(), sim.material, walls, motion, s.margin, s.slack, False)
            spent[tag] += time.perf_counter() - t
            assert over == 0, "a row outgrew its slots: give the bench more settling steps"
    return {tag: models[tag][0].n * steps / spent[tag] for tag in tags}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps timed on each thread count (default 2000)")
    ap.add_argument("--quick", action="store_true", help="tiny sizes, seconds: the mode tests/test_benches.py runs, so that the bench cannot rot")
    args = ap.parse_args()
    import numba

    from cdem_post.shared.threads import use_threads
    from engine_scale import SIZES, set_up

    use_threads(2)
    width, height, tiles = (2.0, 1.5, 3) if args.quick else (SIZES["10k"], 7.5, TILES)
    steps, chunk, settle = (40, 10, 50) if args.quick else (args.steps, 100, SETTLE_STEPS)
    with tempfile.TemporaryDirectory(prefix="cdem-cache-") as tmp:
        os.environ["CDEM_CACHE_DIR"] = os.path.join(tmp, "cache")
        sim, _ = set_up(width, os.path.join(tmp, "run"), height)
        sim.advance(settle, False)  # past the set-up's rebound
        one = copy.deepcopy(sim.state)
        many = tiled(sim.state, tiles)
        print(f"the model: {one.n:,} elements; tiled {tiles} times: {many.n:,} ({one.K} and {many.K} slots a row)", flush=True)
        models = {"single": (one, sim), "tiled": (many, sim)}
        rates = {}
        for threads in (2, 1):
            numba.set_num_threads(threads)
            rates[threads] = side_by_side(models, steps, chunk)
            r = rates[threads]
            print(f"{threads} thread{'s' if threads > 1 else ''}: {one.n:,} elements {r['single'] / 1e6:.2f}, tiled "
                  f"{r['tiled'] / 1e6:.2f} M element-steps/s (ratio {r['tiled'] / r['single']:.2f})", flush=True)
    for tag, n in (("single", one.n), ("tiled", many.n)):
        print(f"speedup_2_threads_{'10k' if tag == 'single' else 'tiled'}: {rates[2][tag] / rates[1][tag]:.2f} ({n:,} elements)")
    print(f"tiled_rate_ratio_vs_10k: {rates[2]['tiled'] / rates[2]['single']:.2f}")


if __name__ == "__main__":
    main()
