"""Wedges: Dahlen's critical taper and the wedge read off a surface (cdem_post.analysis.taper)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cdem_post.analysis.taper import critical_taper_deg, surface_wedge
from cdem_post.errors import CdemInputError


@pytest.mark.parametrize("phi, mu, alpha", [(30, 0.2, 3.9), (34, 0.2, 3.3), (30, 0.4, 8.7), (34, 0.4, 7.1)])
def test_critical_taper_of_dry_sand(phi, mu, alpha):
    # the exact taper for a cohesionless dry wedge on a flat base (the figures issue 37 quotes)
    assert critical_taper_deg(phi, mu) == pytest.approx(alpha, abs=0.06)


def test_critical_taper_solves_dahlens_equation():
    phi, mu, beta = 32.0, 0.3, 2.0
    a = math.radians(critical_taper_deg(phi, mu, beta))
    s = math.sin(math.radians(phi))
    psib = 0.5 * math.asin(math.sin(math.atan(mu)) / s) - 0.5 * math.atan(mu)
    psi0 = 0.5 * math.asin(math.sin(a) / s) - 0.5 * a
    assert a + math.radians(beta) == pytest.approx(psib - psi0, abs=1e-10)
    # no base friction, no taper; a steeper base needs less surface slope; stronger bases more
    assert critical_taper_deg(phi, 0.0) == 0.0
    assert critical_taper_deg(phi, mu, 4.0) < critical_taper_deg(phi, mu, 0.0) < critical_taper_deg(phi, 0.4)
    with pytest.raises(CdemInputError, match="below the internal friction"):
        critical_taper_deg(30.0, 0.6)


def test_a_wedge_read_off_a_noisy_surface():
    # a backstop at 20 km, the surface falling 6 degrees from 2.2 km high to the 1.5 km foreland at the front
    rng = np.random.default_rng(4)
    x = np.arange(0.0, 20000.0, 25.0)
    front_x = 20000.0 - 700.0 / math.tan(math.radians(6.0))
    y = np.where(x > front_x, 1500.0 + (x - front_x) * math.tan(math.radians(6.0)), 1500.0)
    y += rng.uniform(-60.0, 60.0, x.size)  # the disks' bumps (r = 62.5 m)
    front, slope, crest_x, crest_y, foreland = surface_wedge(np.column_stack([x, y]), 20000.0, 500.0, 125.0)
    assert front == pytest.approx(front_x, abs=3 * 62.5) and slope == pytest.approx(6.0, abs=0.3)
    assert foreland == pytest.approx(1500.0, abs=20.0) and crest_x > 19000.0 and crest_y > 2100.0
    # a flat surface has no wedge
    assert np.isnan(surface_wedge(np.column_stack([x, 1500.0 + 0 * x]), 20000.0, 500.0, 125.0)[0])
