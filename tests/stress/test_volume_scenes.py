"""Generated scenes (benchmarks/stress_scenes.py, series 2026) in which the grid once gained
more snow than came in, now gain no more.

A rest is packed where the grid is too coarse for its stable shape: its shape is scaled until
the gain measured on the grid (a one-voxel Heaviside of phi) is 0.9-1 of its volume. Writing
min(phi, psi) leaves the old surface's voxels that the shape buries with their small |phi|
until the interior is renormalised, and those read as part of a voxel, so the gain read
before the renormalisation is low: the shape was made too large and the renormalisation found
the excess. It was booked (a debt paid by later rests, and what no rest paid shows as negative
`discarded`), so the bookkeeping closed, but the grid had made that snow:

- 2026/381 (a plate and a box, calm, -35.8 °C, flux): the rests packed into gaps (twice the
  snowfall) gained up to five times their volume, -2.5 % of the snowfall;
- 2026/515 (two boxes in the CFD wind, -6.1 °C, flux): -0.9 %.

A packed rest's gain is now measured after the renormalisation of the voxels it wrote or
buried (LocalLevelSetUpdater::writeRenormalized). A rest that gains too much even at the
smallest scale is not written, and its buried voxels are no longer renormalised either: they
were the old surface's, and what their renormalisation gained was booked against the rest.
The invariant checked is the series' own: discarded >= -1e-3 of the snowfall, the tolerance of
the bookkeeping itself.

In few-package scenes the renormalisation after an update can gain more than the update's rests
can pay, and with no later rests the debt stayed. The grid now gives the debt back where it
gained it, by an even retreat of that update's surface (LocalLevelSetUpdater::shave), so the
second group asks more: discarded >= -1e-6 of the snowfall. That is float phi's rounding of the
shaved voxels, three orders under the bookkeeping's tolerance, and far under the 0.1-7.8 % of
the snowfall these scenes made before.
"""

from __future__ import annotations

import pytest

from benchmarks.stress_scenes import BOOKKEEPING, run_scene, scene_spec, tiny_cfd_fields

SEED = 2026
FIELDS = (3.0, 8.0)  # the benchmark's two CFD winds: the series' scenes depend on the count


@pytest.fixture(scope="module")
def fields(tmp_path_factory):
    return tiny_cfd_fields(tmp_path_factory.mktemp("cfd"), FIELDS)


# Scenes whose grid made 0.1-7.8 % of their snowfall: per package with one to four packages
# and no relaxation or packing (18, 208, 544, 618, 808), and flux (481, 719) whose last packed
# crumbs were re-distanced into more than they carried.
GRID_MADE_SNOW = (18, 208, 544, 618, 808, 481, 719)
SHAVED = 1e-6


def check(index: int, fields: list) -> None:
    spec = scene_spec(SEED, index, len(FIELDS))
    assert spec.deposition == "flux"
    result = run_scene(spec, fields)
    stats = result["stats"]
    assert result["failures"] == [], spec.label()
    assert stats["packed"] > 0.1 * stats["emitted"], spec.label()  # it packs: it tests that
    assert stats["discarded"] >= -BOOKKEEPING * stats["emitted"], spec.label()


def test_calm_scene_packs_no_more_than_its_rests():
    assert scene_spec(SEED, 381, len(FIELDS)).wind == "calm"
    check(381, [])


@pytest.mark.cfd
def test_cfd_scene_packs_no_more_than_its_rests(fields):
    assert scene_spec(SEED, 515, len(FIELDS)).wind == "cfd"
    check(515, fields)


@pytest.mark.cfd
@pytest.mark.parametrize("index", GRID_MADE_SNOW)
def test_the_grid_gives_back_what_it_gained(index, fields):
    spec = scene_spec(SEED, index, len(FIELDS))
    result = run_scene(spec, fields if spec.wind == "cfd" else [])
    stats = result["stats"]
    assert result["failures"] == [], spec.label()
    assert stats["discarded"] >= -SHAVED * stats["emitted"], spec.label()
