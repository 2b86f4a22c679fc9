"""Jupyter: the rich displays of a Run and an Increment, and the inline viewer cdem_post.show."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest

import cdem_post
from tests.conftest import REPO


@pytest.fixture(scope="module")
def sample():
    return cdem_post.open(REPO / "sample_runs" / "normal-fault", use_store=False)


def html_of(value) -> str:
    """What Jupyter shows for a value: IPython's formatters, with the displays cdem_post registers."""
    from IPython.core.interactiveshell import InteractiveShell

    shell = InteractiveShell.instance()
    assert cdem_post.register_displays(shell)
    return shell.display_formatter.format(value)[0]["text/html"]


def test_a_runs_html_names_its_increments_and_elements_and_embeds_a_picture(sample):
    page = html_of(sample)
    last = sample[-1]
    assert f"{len(sample)} (numbers {sample.numbers[0]} to {sample.numbers[-1]})" in page
    assert f"{int(last.present.sum()):,} at the last" in page
    png = base64.b64decode(re.search(r"data:image/png;base64,([A-Za-z0-9+/=]+)", page).group(1))
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 2000


def test_an_increments_html_gives_its_number_and_counts(sample):
    page = html_of(sample[3])
    assert "3 (number 3)" in page and f"{len(sample[3]):,} rows" in page and "data:image/png;base64," in page


def test_show_draws_every_present_element_at_its_true_radius(sample):
    from bokeh.models import Circle
    from bokeh.plotting import figure as _figure

    Figure = type(_figure())

    other = cdem_post.open(REPO / "sample_runs" / "reverse-fault", use_store=False)
    viewer = cdem_post.show(sample, other)
    figs = sorted((m for m in viewer.layout.select({"type": Figure}) if (m.name or "").startswith("drawing-")),
                  key=lambda m: m.name)
    assert len(figs) == 2
    for fig, run, source in zip(figs, (sample, other), viewer.sources):
        (glyph,) = [r for r in fig.renderers if isinstance(getattr(r, "glyph", None), Circle)]
        assert glyph.data_source is source and glyph.glyph.radius == "r"  # radius in data units (metres)
        last = run[-1]
        keep = last.present
        np.testing.assert_allclose(source.data["r"], last.radius[keep], rtol=1e-6)
        np.testing.assert_allclose(source.data["x"], last.x[keep], rtol=1e-6)
        np.testing.assert_array_equal(source.data["row"], np.flatnonzero(keep))
    # every chosen increment of every colouring is in the page, with positions once per increment
    assert len(viewer.shapes[0]) == len(viewer.frames[0]["layer"]) == len(sample) - (sample.equilibration_increment or 0)
    assert set(viewer.frames[0]) == {"layer", "gamma_max", "displacement", "uplift"}  # no stress: no sigma_1
    page = viewer.html()
    assert "Bokeh" in page and "<script" in page and "cdn.bokeh.org" not in page  # BokehJS embedded: works offline


def test_show_needs_a_run():
    with pytest.raises(cdem_post.CdemInputError):
        cdem_post.show()


def test_show_colours_by_the_seismic_section(sample):
    from cdem_post.analysis.quantities import values

    viewer = cdem_post.show(sample, colors=("layer", "seismic"), max_increments=2)
    assert set(viewer.frames[0]) == {"layer", "seismic"}
    last = viewer.frames[0]["seismic"][-1]
    inc = sample[-1]
    expected = values(sample, -1, "seismic")[inc.present]
    np.testing.assert_allclose(np.asarray(last.data["value"], dtype=float), expected, rtol=1e-5, equal_nan=True)
