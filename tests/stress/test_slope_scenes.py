"""Sixteen generated scenes (benchmarks/stress_scenes.py, series 2026) that once broke the
free-snow slope bound, max slope <= 90° - θ_AOR + 5°, now keep it and every other invariant.

All have few updates and big packages for their voxel, so one deposit or one relaxation
shapes most of their snow:

- a deposit near a solid's edge, lowered by the eps shift, hangs over the edge: snow with air
  under it (scene 30: a sheet on the ground slab's side, 87° against 83.8°). The repose
  relaxation was seeded at up-facing faces only, so it never saw the vertical and overhanging
  faces; now every face steeper than the bound seeds it;
- the relaxation cuts a face only as deep as its cone and leaves the cut itself steep above a
  solid's edge (scene 729: 67° after the deposits, 88° after the relaxation, against 71.9°).
  It now checks its own cut, pass after pass, until it removes nothing;
- the slope measure read the normal on the snow-only grid, max(snow, -solid), whose samples
  within 1 + sqrt(3) voxels of a solid take the solid's face (scene 880: a 69.8° face of snow
  between the ground and the bowl's block, 2.1 voxels from both, read 78.2° against 78.0°).
  It reads the snows now, as the collision test and the relaxation do.

Measured as the series last ran, each under its bound: 74.9° (30), 53.4° (126), 80.8° (702),
48.6° (714), 57.6° (729), 52.5° (824), 55.4° (880) (880 read 76.7° while free surface began
two voxels from a solid; its steepest face lies nearer); flux: 73.7° (287), 72.3° (749),
36.0° (767), 58.6° (311), and 13, 149, 301, 337 and 745 with no free snow face sqrt(6) voxels
from every solid (0°).
The 5° tolerance is the scatter of the central-difference normal on a resolved repose face
with margin (exact cones read within 0.2°, tests/unit/test_core_scene.py).

The series draws the deposition too (flux on odd indices): those seven run per package, as
they did when they broke the bound. Seven flux scenes of the series broke it too, in a sparse
stage (a few packages of 6-17 voxels, one growth per round):

- the relaxation's cut left its own new face unchecked: the face runs between a cut voxel
  (now well outside, so not a seed) and the uncut voxel beside it (not written, so not a
  seed). Scene 13: 61.2° after the growth, 72.3° after the relaxation, against 66.3°. The
  voxels beside a cut are now checked in the next pass (56.8°);
- a crowd of settles on a few voxels that may hold snow (a bowl's rim, scene 745) was laid as
  a column a voxel wide and six tall, 84.2° against 61.3°. A growth now lays at most the
  band's half width on a voxel and piles the rest as f_c shapes;
- the slope measure's free surface began two voxels from a solid, inside the reach of its
  normal's stencil (sqrt(6) voxels): two facets of scene 749 at 2.07 voxels from the bowl read
  its wall, 82.8° against 80.6°. Free surface now starts at sqrt(6) voxels.

Two more flux scenes, each with a kernel under a voxel in cold snow, broke it once what
crowds past a share's cap waited for the next growth: the stage's closing growth, which
nothing relaxes, laid up to the 3-voxel cap on a footprint a voxel wide (2026/301, two
spheres at -25.4 °C, kernel 0.64 voxel: 87.9° against 59.3°; 2026/311, a bowl at -7.1 °C,
kernel 0.62 voxel: 89.6° against 73.2°). A layer is now also no thicker than one kernel's
bump can stand at the angle of repose, (3 sqrt(3) / 8) R tan(90° - θ_AOR): 0.7 voxel for
301. Capping them so only became possible once packed rests stopped gaining more than their
volume (test_volume_scenes.py): the extra piling had made the grid create 1.4 times the
snowfall.

A flux layer is then at most 3 voxels thick, grown in passes of one voxel (4 with rounding),
and so is each of its up to 3 volume corrections: at most 16 passes a growth. Before the
bound scene 13 took 826 passes in 5 growths.
"""

from __future__ import annotations

import dataclasses

import pytest

from benchmarks.stress_scenes import run_scene, scene_spec, tiny_cfd_fields

SEED = 2026
FIELDS = (3.0, 8.0)  # the benchmark's two CFD winds: the series' scenes depend on the count
# (index, deposition): the series' own deposition for the flux ones (odd indices).
CALM_OR_UNIFORM = [(i, "package") for i in (30, 126, 702, 714, 729, 880)]
CALM_OR_UNIFORM += [(i, "flux") for i in (149, 301, 311, 337, 745, 767)]
CFD = [(824, "package")]  # a bowl at -31.5 °C in the CFD wind (89.0° against 58.4° before)
CFD += [(i, "flux") for i in (13, 287, 749)]
PASSES_PER_GROWTH = 16  # 4 passes (3 voxels, and rounding) for the layer and each of 3 corrections


@pytest.fixture(scope="module")
def fields(tmp_path_factory):
    return tiny_cfd_fields(tmp_path_factory.mktemp("cfd"), FIELDS)


def check(index: int, deposition: str, fields: list) -> None:
    spec = dataclasses.replace(scene_spec(SEED, index, len(FIELDS)), deposition=deposition)
    result = run_scene(spec, fields)
    stats = result["stats"]
    assert result["failures"] == [], spec.label()
    assert stats["deposited"] > 0.0, spec.label()
    if deposition == "flux":
        assert scene_spec(SEED, index, len(FIELDS)).deposition == "flux"
        assert stats["growthPasses"] <= PASSES_PER_GROWTH * stats["subSteps"], spec.label()


@pytest.mark.parametrize(("index", "deposition"), CALM_OR_UNIFORM)
def test_scene_keeps_the_slope_bound(index, deposition):
    assert scene_spec(SEED, index, len(FIELDS)).wind in ("calm", "uniform")
    check(index, deposition, [])


@pytest.mark.cfd
@pytest.mark.parametrize(("index", "deposition"), CFD)
def test_cfd_scene_keeps_the_slope_bound(index, deposition, fields):
    assert scene_spec(SEED, index, len(FIELDS)).wind == "cfd"
    check(index, deposition, fields)
