"""A generated scene (benchmarks/stress_scenes.py, series 2026) in which a package stepped
through a surface until its step limit now settles.

Eq. 3.18 bounds a flight step by 0.9 * 2 beta because a step starts at phi >= beta (nearer,
it collides), so it ends where the level set's band still gives a normal. A package that the
snow grew around is lifted back onto the surface and starts its next step at phi = 0: in
2026/741 (a bowl, a box and a plate in the CFD wind, -21.5 °C, flux, 12.6-voxel packages) one
falling at 1.36 m/s stepped 3.3 voxels into the ground slab, beyond the band (3 voxels), where
snap() finds no normal. Lifted again, it stepped through again, 200 000 times: discarded,
2.1 % of the scene's snowfall. A step that ends beyond the band now goes in where it crossed
the surface, found by bisection along the step (PackageMover::crossing).
"""

from __future__ import annotations

import pytest

from benchmarks.stress_scenes import run_scene, scene_spec, tiny_cfd_fields

SEED = 2026
FIELDS = (3.0, 8.0)  # the benchmark's two CFD winds: the series' scenes depend on the count


@pytest.fixture(scope="module")
def fields(tmp_path_factory):
    return tiny_cfd_fields(tmp_path_factory.mktemp("cfd"), FIELDS)


@pytest.mark.cfd
def test_a_package_lifted_onto_the_surface_does_not_step_through_it(fields):
    spec = scene_spec(SEED, 741, len(FIELDS))
    assert spec.wind == "cfd" and spec.deposition == "flux"
    result = run_scene(spec, fields)
    stats = result["stats"]
    assert result["failures"] == [], spec.label()
    assert stats["discardedPackages"] == 0, spec.label()
    assert stats["discarded"] < 1e-6 * stats["emitted"], spec.label()
