"""Zero-phase wavelets in time and their amplitude spectra (time in seconds, frequency in hertz).

- **Ricker** of peak frequency f: ``w(t) = (1 − 2π²f²t²) exp(−π²f²t²)`` (peak 1 at t = 0), whose
  Fourier transform is ``(2/√π) ν²/f³ exp(−ν²/f²)``. Its troughs lie at ``±√(3/2)/(π f)``; the
  dominant period (twice the peak-to-trough time, Kallweit & Wood 1982) is ``2√(3/2)/(π f) ≈ 0.78/f``,
  so the tuning thickness of a bed, a quarter of the dominant wavelength, is ``v √(3/2)/(2π f)``.
- **Ormsby** of corner frequencies f1 < f2 < f3 < f4: the trapezoid spectrum (0 below f1, rising
  to 1 at f2, flat to f3, falling to 0 at f4) divided by ``(f3 + f4) − (f1 + f2)`` so the wavelet's
  peak is 1; in time the difference of sinc² terms. It rings (its sinc² tails decay as 1/t²): in time
  it is cut at ±4/f2 with a Hann taper (the spectrum used by the PSF image is the trapezoid itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cdem_post.errors import CdemInputError

WAVELETS = ("ricker", "ormsby")


@dataclass(frozen=True)
class Wavelet:
    """A zero-phase wavelet (module docstring): ``kind`` "ricker" with ``peak_hz``, or "ormsby" with
    the four ``corners_hz``."""

    kind: str = "ricker"
    peak_hz: float = 25.0
    corners_hz: tuple[float, float, float, float] | None = None

    def __post_init__(self):
        if self.kind not in WAVELETS:
            raise CdemInputError(f"--wavelet {self.kind!r}: expected one of {', '.join(WAVELETS)}")
        if self.kind == "ricker" and not (math.isfinite(self.peak_hz) and self.peak_hz > 0):
            raise CdemInputError(f"--frequency {self.peak_hz}: expected a peak frequency above 0 Hz")
        if self.kind == "ormsby":
            c = self.corners_hz
            if c is None or len(c) != 4 or not all(math.isfinite(v) for v in c) or not (0 <= c[0] < c[1] <= c[2] < c[3]):
                raise CdemInputError(f"--ormsby {c}: expected four frequencies f1 < f2 <= f3 < f4 (Hz), "
                                     "e.g. --ormsby 5,10,40,60")

    @property
    def label(self) -> str:
        if self.kind == "ricker":
            return f"Ricker {self.peak_hz:g} Hz"
        return "Ormsby " + "-".join(f"{v:g}" for v in self.corners_hz) + " Hz"

    @property
    def dominant_hz(self) -> float:
        """The frequency that sets the wavelength: the Ricker's peak, the middle of the Ormsby's pass band."""
        if self.kind == "ricker":
            return self.peak_hz
        return 0.5 * (self.corners_hz[1] + self.corners_hz[2])

    @property
    def highest_hz(self) -> float:
        """The frequency above which the spectrum is negligible (Ricker: 2.5 × peak, 1e-4 of its peak;
        Ormsby: f4)."""
        return 2.5 * self.peak_hz if self.kind == "ricker" else float(self.corners_hz[3])

    @property
    def half_length_s(self) -> float:
        """Half the wavelet's support in time (Ricker: 1.5 / peak, where it is below 1e-8)."""
        return 1.5 / self.peak_hz if self.kind == "ricker" else 4.0 / self.corners_hz[1]

    def time(self, t) -> np.ndarray:
        """The wavelet at times ``t`` (s), peak 1 at 0."""
        t = np.asarray(t, dtype=np.float64)
        if self.kind == "ricker":
            a = (math.pi * self.peak_hz * t) ** 2
            return (1.0 - 2.0 * a) * np.exp(-a)
        f1, f2, f3, f4 = self.corners_hz
        term = lambda f: f * f * np.sinc(f * t) ** 2  # noqa: E731  (numpy's sinc is sin(πx)/(πx))
        high = (term(f4) - term(f3)) / (f4 - f3)
        low = (term(f2) - (term(f1) if f1 > 0 else 0.0)) / (f2 - f1)
        w = (high - low) / ((f3 + f4) - (f1 + f2))
        half = self.half_length_s
        return np.where(np.abs(t) < half, w * 0.5 * (1.0 + np.cos(np.pi * t / half)), 0.0)

    def spectrum(self, f) -> np.ndarray:
        """The amplitude spectrum (the Fourier transform of :meth:`time`, real: zero phase) at ``f`` (Hz)."""
        f = np.abs(np.asarray(f, dtype=np.float64))
        if self.kind == "ricker":
            p = self.peak_hz
            return 2.0 / math.sqrt(math.pi) * f * f / p ** 3 * np.exp(-(f / p) ** 2)
        f1, f2, f3, f4 = self.corners_hz
        trapezoid = np.clip(np.minimum((f - f1) / (f2 - f1), (f4 - f) / (f4 - f3)), 0.0, 1.0)
        return trapezoid / ((f3 + f4) - (f1 + f2))

    def table(self, samples_per_peak: int = 64) -> tuple[np.ndarray, float]:
        """The wavelet sampled from −half_length to +half_length: (values, time step in s)."""
        dt = 1.0 / (self.highest_hz * samples_per_peak)
        n = int(math.ceil(self.half_length_s / dt))
        return self.time(np.arange(-n, n + 1) * dt), dt

    def tuning_thickness_m(self, velocity_m_s: float) -> float:
        """A quarter of the dominant wavelength in a medium of ``velocity_m_s`` (Ricker: module
        docstring; Ormsby: the peak-to-trough time measured on the wavelet)."""
        if self.kind == "ricker":
            return velocity_m_s * math.sqrt(1.5) / (2.0 * math.pi * self.peak_hz)
        w, dt = self.table()
        half = w[w.size // 2:]
        trough = int(np.argmin(half))
        return velocity_m_s * trough * dt / 2.0
