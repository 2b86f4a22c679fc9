"""How fast a synthetic seismic section is made (issue 34's target: one 100,000-element increment at
10 m pixels by PSF in <= 3 s, on 2 cores), beside the pipeline a group would write with bruges and
scipy (each pixel the nearest element's impedance by a k-d tree, bruges' acoustic reflectivity and
Ricker, scipy's FFT convolution along the columns at one velocity: a 1-D image, no PSF).

The increment is cdem2D's FTB.txt (42,409 elements, ../shared/data) laid side by side with itself to
100,000 elements (bench/structure_speed.py's tiling). Figures are medians of ``--repeat`` runs after a
warm-up (numba compiles on first use). The structure labels (the structure analysis, timed by
bench/structure_speed.py) are left out of both sides: ``seismic_s_100k`` is the image.

    python bench/seismic_speed.py [--ftb ../shared/data/FTB.txt] [--repeat 3] [--quick]

Last lines: ``seismic_ratio_vs_bruges: R`` (their time over ours) where bruges is installed (the
``bench`` extra), then ``seismic_s_100k: S``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, HERE)

import cdem_post  # noqa: E402
from cdem_post.analysis.seismic import SeismicSettings, Wavelet, section  # noqa: E402
from structure_speed import TARGET_ELEMENTS, tiled_ftb  # noqa: E402

PIXEL_M = 10.0


def peer_image(inc, table, pixel_m: float, frequency_hz: float, velocity_m_s: float):
    """The bruges + scipy pipeline (module docstring), on the same grid extent as ours."""
    import bruges
    from scipy.signal import fftconvolve
    from scipy.spatial import cKDTree

    free = inc.present & ~inc.is_wall
    x, y = inc.x[free], inc.y[free]
    vp, rho = table.element_values(inc.layer[free])
    xs = np.arange(x.min(), x.max(), pixel_m)
    ys = np.arange(y.max() + 200.0, y.min() - 200.0, -pixel_m)
    gx, gy = np.meshgrid(xs, ys)
    dist, k = cKDTree(np.column_stack([x, y])).query(np.column_stack([gx.ravel(), gy.ravel()]), workers=-1)
    outside = (dist > 1.5 * inc.radius[free].max()).reshape(gx.shape)
    v = np.where(outside, 1500.0, vp[k].reshape(gx.shape))
    d = np.where(outside, 1025.0, rho[k].reshape(gx.shape))
    refl = bruges.reflection.acoustic_reflectivity(v, d, axis=0)
    dt = 2.0 * pixel_m / velocity_m_s  # the depth sample as two-way time at one velocity
    wavelet = bruges.filters.ricker(0.128, dt, frequency_hz)
    wavelet = np.asarray(wavelet[0] if isinstance(wavelet, tuple) else wavelet)  # (wavelet, t) in bruges 0.5
    return fftconvolve(refl, wavelet[:, None], mode="same", axes=0)


def median_time(fn, repeat: int):
    fn()  # warm-up: numba's compilation, caches
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ftb", default=os.path.join(HERE, "..", "..", "shared", "data", "FTB.txt"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="a sample run's last increment, one repeat (the mode "
                    "tests/test_benches.py runs)")
    args = ap.parse_args(argv)
    if args.quick:
        run = cdem_post.open(os.path.join(HERE, "..", "sample_runs", "normal-fault"))
        index, args.repeat, name = -1, 1, "sample normal-fault"
    elif not os.path.exists(args.ftb):
        print(f"FTB.txt not found at {args.ftb}: give --ftb", file=sys.stderr)
        return 2
    else:
        run, index, name = tiled_ftb(args.ftb, TARGET_ELEMENTS), 1, "100k"
    inc = run[index]
    settings = SeismicSettings(Wavelet("ricker", 25.0), method="psf", pixel_m=PIXEL_M)
    ours, s = median_time(lambda: section(run, index, settings), args.repeat)
    conv, _ = median_time(lambda: section(run, index, SeismicSettings(pixel_m=PIXEL_M)), args.repeat)
    print(f"{name} increment: {int((inc.present & ~inc.is_wall).sum()):,} elements, image "
          f"{s.amplitude.shape[1]} x {s.amplitude.shape[0]} pixels of {PIXEL_M:g} m")
    print(f"ours, 1-D convolution (stretched by the local velocity): {conv:.2f} s")
    try:
        import bruges  # noqa: F401
    except ImportError:
        print("bruges is not installed (pip install -e '.[bench]'): the peer is left out")
    else:
        theirs, _ = median_time(lambda: peer_image(inc, s.table, PIXEL_M, 25.0, s.background_velocity_m_s),
                                args.repeat)
        print(f"bruges + scipy, 1-D at one velocity: {theirs:.2f} s")
        print(f"seismic_ratio_vs_bruges: {theirs / ours:.2f}   (their 1-D image's time over our PSF image's)")
    print(f"seismic_s_100k: {ours:.2f}   (target <= 3 s, issue 34)" if not args.quick else
          f"seismic_s_sample: {ours:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
