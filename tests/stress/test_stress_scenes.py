"""20 seeded random scenes (benchmarks/stress_scenes.py) keep every core invariant.

The benchmark runs 1000 of the same series (benchmarks/bench_stress_scenes.py); here the
first 20 of another seed, with one tiny precomputed CFD wind among the winds.
"""

from __future__ import annotations

import pytest

from benchmarks.stress_scenes import run_scene, scene_spec, tiny_cfd_fields

pytestmark = pytest.mark.cfd  # and stress, by its folder

SEED = 7
COUNT = 20
# A runaway (packages that never settle) takes minutes; one scene takes seconds even on a
# loaded machine.
CAP_SECONDS = 120.0


@pytest.fixture(scope="module")
def fields(tmp_path_factory):
    return tiny_cfd_fields(tmp_path_factory.mktemp("cfd"), (5.0,))


def test_the_series_covers_every_kind():
    specs = [scene_spec(SEED, i, 1) for i in range(COUNT)]
    kinds = {o.kind for s in specs for o in s.objects}
    assert kinds == {"box", "sphere", "plate", "overhang", "bowl"}
    assert {s.wind for s in specs} == {"calm", "uniform", "cfd"}
    assert [s.deposition for s in specs].count("flux") == COUNT // 2
    assert scene_spec(SEED, 3, 1) == specs[3]  # each scene from (seed, index) alone


@pytest.mark.parametrize("index", range(COUNT))
def test_random_scene_keeps_the_invariants(index, fields):
    spec = scene_spec(SEED, index, len(fields))
    result = run_scene(spec, fields)
    assert result["failures"] == [], spec.label()
    assert result["seconds"] < CAP_SECONDS, spec.label()
    assert result["stats"]["emitted"] > 0
