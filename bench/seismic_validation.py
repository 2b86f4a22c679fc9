"""Synthetic seismic against analytic answers and beside the runs it images (docs/SEISMIC.md).

1. A flat interface: the image is the wavelet scaled by the reflection coefficient at the interface's
   depth (1-D convolution with a velocity contrast, stretched; PSF with one velocity): the largest
   error in % of R.
2. A wedge (a slow bed thickening to 60 m): the thickness of the largest composite amplitude against
   the tuning thickness λ/4 (the dominant wavelength's quarter, wavelets.py).
3. The PSF's dip limit: the amplitude of a dipping interface, over dips 0-80°, for maximum angles 30,
   45 and 60°, as a fraction of a flat one's.
4. SEG-Y read back by segyio and by obspy: identical traces and x.
5. The bundled sample runs: their seismic (PSF) beside their layers; one run by convolution and PSF,
   with damage and noise.

Pictures go to --figures (default docs/seismic); prints the figures, and last
``seismic_validation_worst_flat_error_percent: X``. ``--quick``: coarser checks, one sample run,
pictures in the work folder.

    python bench/seismic_validation.py [--work DIR] [--figures DIR] [--quick]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import cdem_post  # noqa: E402
from cdem_post.analysis.seismic import SeismicSettings, Wavelet, image, seismic  # noqa: E402

RICKER = Wavelet("ricker", 25.0)
SAMPLES = ("normal-fault", "growth-normal-fault", "reverse-fault", "growth-fold-thrust-belt", "detachment")


def flat(method: str, dz: float = 1.0):
    nz, nx = 600, (4 if method == "convolution" else 64)
    z = (np.arange(nz) + 0.5) * dz
    vp, rho = np.full((nz, nx), 2500.0), np.full((nz, nx), 2200.0)
    if method == "convolution":
        vp[300:], rho[300:] = 3000.0, 2300.0
        lag = np.where(z < 300.0, 2 * (z - 300.0) / 2500.0, 2 * (z - 300.0) / 3000.0)
    else:
        rho[300:] = 2500.0
        lag = 2 * (z - 300.0) / 2500.0
    imp = vp * rho
    r = (imp[-1, 0] - imp[0, 0]) / (imp[-1, 0] + imp[0, 0])
    amp, _ = image(vp, rho, dz, SeismicSettings(RICKER, method=method), 2500.0)
    trace = amp[:, nx // 2]
    return z, trace, r * RICKER.time(lag), 100.0 * np.abs(trace - r * RICKER.time(lag)).max() / abs(r)


def wedge(dz: float):
    nz, nx = int(300 / dz), int(60 / dz)
    vp, rho = np.full((nz, nx), 3000.0), np.full((nz, nx), 2300.0)
    top = int(100 / dz)
    for j in range(nx):
        vp[top:top + j, j] = 2400.0
    amp, _ = image(vp, rho, dz, SeismicSettings(RICKER), 3000.0)
    thickness = np.arange(nx) * dz
    return thickness, np.abs(amp).max(axis=0)


def dipping(dip_deg: float, max_angle: float, n: int, dz: float = 5.0) -> float:
    ys, xs = (np.mgrid[0:n, 0:n] + 0.5) * dz
    t = math.radians(dip_deg)
    d = ((ys - n * dz / 2) * math.cos(t) - (xs - n * dz / 2) * math.sin(t)) / dz
    rho = 2200.0 + 300.0 * np.clip(d + 0.5, 0.0, 1.0)
    amp, _ = image(np.full((n, n), 2500.0), rho, dz, SeismicSettings(RICKER, method="psf", max_angle_deg=max_angle),
                   2500.0)
    c = slice(n // 4, 3 * n // 4)
    return float(np.abs(amp[c, c]).max())


def sample_pictures(name: str, figures: str, work: str) -> dict:
    from cdem_post.render import elements as el
    from cdem_post.render.seismic import draw_labels, draw_section, title
    from cdem_post.seismic import write_section

    run = cdem_post.open(os.path.join(ROOT, "sample_runs", name))
    s = seismic(run, "last", SeismicSettings(method="psf"))[0]
    write_section(s, work, name)
    inc = run[-1]
    span = (s.x_m[-1] - s.x_m[0]) / (s.y_m[0] - s.y_m[-1])
    fig, axes = plt.subplots(2, 1, figsize=(11, min(2 * 11 / span + 1.5, 13)), layout="constrained", sharex=True)
    el.draw_elements(axes[0], inc, el.layer_colors(inc, run.parameters))
    axes[0].set_aspect("equal")
    axes[0].set_ylim(s.y_m[-1], s.y_m[0])
    axes[0].set_title(f"{name}: layers at increment {inc.number}", fontsize=9, loc="left")
    axes[0].set_ylabel("elevation (m)")
    draw_section(axes[1], s)
    draw_labels(axes[1], s, alpha=0.35)
    axes[1].set_title(title(s) + "; red: fault mask, colours: horizons", fontsize=9, loc="left")
    path = os.path.join(figures, f"{name}.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    faults = len(np.unique(s.labels["fault_id"])) - 1
    on = float(np.abs(s.amplitude[s.labels["horizon"] > 0]).mean() / np.abs(s.amplitude[s.labels["layer"] > 0]).mean())
    return {"path": path, "faults": faults, "horizon_contrast": on, "shape": s.amplitude.shape, "pixel": s.pixel_m}


def methods_picture(figures: str) -> str:
    from cdem_post.render.seismic import draw_section, title

    run = cdem_post.open(os.path.join(ROOT, "sample_runs", "growth-normal-fault"))
    cases = [SeismicSettings(), SeismicSettings(method="psf", max_angle_deg=30.0),
             SeismicSettings(method="psf", damage="gamma_max"),
             SeismicSettings(Wavelet("ricker", 15.0), method="psf", noise=3.0)]
    from cdem_post.analysis.seismic import section

    fig, axes = plt.subplots(2, 2, figsize=(12, 9), layout="constrained", sharex=True, sharey=True)
    for ax, settings in zip(axes.ravel(), cases):
        s = section(run, -1, settings)
        draw_section(ax, s)
        extra = f", damage {settings.damage}" if settings.damage != "none" else ""
        extra += f", noise S/N {settings.noise:g}" if settings.noise else ""
        ax.set_title(title(s).split(" — ")[1] + extra, fontsize=9, loc="left")
    path = os.path.join(figures, "methods.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", help="folder for the sections' files (default: a temporary folder)")
    ap.add_argument("--figures", help="folder for the pictures (default docs/seismic; --quick: the work folder)")
    ap.add_argument("--quick", action="store_true", help="coarser checks and one sample run")
    args = ap.parse_args(argv)
    work = args.work or tempfile.mkdtemp(prefix="seismic_validation_")
    figures = args.figures or (work if args.quick else os.path.join(ROOT, "docs", "seismic"))
    os.makedirs(work, exist_ok=True)
    os.makedirs(figures, exist_ok=True)

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), layout="constrained")
    errors = {}
    for method, ax in zip(("convolution", "psf"), axes[:2]):
        z, trace, expected, err = flat(method)
        errors[method] = err
        ax.plot(expected, z, "k", lw=3, alpha=0.35, label="R × wavelet (analytic)")
        ax.plot(trace, z, "C3", lw=1, label=f"{method} (error {err:.2f} % of R)")
        ax.set_ylim(420, 180)
        ax.set_xlabel("amplitude")
        ax.set_ylabel("depth (m)")
        ax.legend(fontsize=8, loc="lower right")
        ax.set_title(f"flat interface, {method}", fontsize=9, loc="left")
    thickness, amp = wedge(0.5 if args.quick else 0.25)
    tuned = float(thickness[np.argmax(amp)])
    expected = RICKER.tuning_thickness_m(2400.0)
    ax = axes[2]
    ax.plot(thickness, amp, "C0")
    ax.axvline(expected, color="k", ls="--", label=f"λ/4 = {expected:.1f} m")
    ax.axvline(tuned, color="C3", ls=":", label=f"largest amplitude at {tuned:.2f} m")
    ax.set_xlabel("bed thickness (m)")
    ax.set_ylabel("largest |amplitude|")
    ax.legend(fontsize=8)
    ax.set_title("wedge, Ricker 25 Hz, bed 2400 m/s", fontsize=9, loc="left")
    fig.savefig(os.path.join(figures, "analytic.png"), dpi=110)
    plt.close(fig)
    print("| check | measured | expected | error |\n|---|---|---|---|")
    for method, err in errors.items():
        print(f"| flat interface, {method} | wavelet × R | wavelet × R | {err:.2f} % of R |")
    print(f"| wedge tuning thickness | {tuned:.2f} m | λ/4 = {expected:.2f} m | {100 * (tuned - expected) / expected:+.1f} % |")

    n = 200 if args.quick else 400
    dips = [0, 20, 40, 60, 80] if args.quick else list(range(0, 81, 5))
    fig, ax = plt.subplots(figsize=(6.5, 4), layout="constrained")
    print("\n| max angle | " + " | ".join(f"{d}°" for d in dips) + " |\n|---|" + "---|" * len(dips))
    worst_beyond = 0.0
    for max_angle in ((45.0,) if args.quick else (30.0, 45.0, 60.0)):
        flat_amp = dipping(0.0, max_angle, n)
        rel = [dipping(d, max_angle, n) / flat_amp for d in dips]
        worst_beyond = max([worst_beyond] + [r for d, r in zip(dips, rel) if d >= max_angle + 10.0])
        ax.plot(dips, rel, "o-", ms=3, label=f"max angle {max_angle:g}°")
        print(f"| {max_angle:g}° | " + " | ".join(f"{r:.3f}" for r in rel) + " |")
    ax.plot(dips, np.cos(np.radians(dips)), "k:", label="cos(dip)")
    ax.axhline(0.05, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("reflector dip (°)")
    ax.set_ylabel("amplitude / a flat reflector's")
    ax.legend(fontsize=8)
    ax.set_title("PSF image of a dipping interface", fontsize=9, loc="left")
    fig.savefig(os.path.join(figures, "psf_dip.png"), dpi=110)
    plt.close(fig)
    print(f"\nlargest amplitude 10° or more beyond the maximum angle: {100 * worst_beyond:.2f} % of a flat reflector's")

    rows = []
    for name in (SAMPLES[:1] if args.quick else SAMPLES):
        rows.append((name, sample_pictures(name, figures, work)))
    print("\n| run | image (px) | pixel | faults labelled | horizon pixels' \\|amplitude\\| / model mean |\n|---|---|---|---|---|")
    for name, r in rows:
        print(f"| {name} | {r['shape'][1]} × {r['shape'][0]} | {r['pixel']:g} m | {r['faults']} | {r['horizon_contrast']:.2f} |")
    from cdem_post.seismic import read_segy

    sgy = os.path.join(work, f"seismic_{cdem_post.open(os.path.join(ROOT, 'sample_runs', SAMPLES[0]))[-1].number}.sgy")
    back = read_segy(sgy)
    same = np.array_equal(back["amplitude"], np.load(sgy.replace(".sgy", ".npy")))
    try:
        import obspy

        st = obspy.read(sgy, format="SEGY")
        same_obspy = np.array_equal(np.stack([tr.data for tr in st]).T, back["amplitude"])
    except ImportError:
        same_obspy = None
    print(f"\nSEG-Y read back: segyio identical {same}, obspy identical {same_obspy}")
    if not args.quick:
        methods_picture(figures)
    print(f"pictures: {os.path.abspath(figures)}")
    print(f"seismic_validation_worst_flat_error_percent: {max(errors.values()):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
