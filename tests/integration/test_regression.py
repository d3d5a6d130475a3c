"""The stage loop's answer for a fixed seed, held against a stored reference.

A restructuring must not change what a run computes: a windless and a windy run with a fixed
seed give the stored stats.json volumes (1e-12 relative: the same arithmetic in the same order
reproduces them to the last bit, the margin is for a libm that rounds one ulp differently) and
the stored depth raster. A change that is meant to alter the answer (a new deposition, a fixed
physics bug) rewrites the references, and its commit says why:

    python -m tests.integration.test_regression
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from coupler.loop.stages import run_case
from tests.helpers.cases import TINY_CUBE, make_case

REFERENCES = Path(__file__).resolve().parents[1] / "data" / "regression"

CASES = {
    # Two stages of 1.7 voxels each on the overhang: slides, packs and the repose rule all act.
    "windless": (
        "overhang",
        {
            "snowfall.stages": 2,
            "snowfall.depth": 0.05,
            "levelSet.voxelSize": 0.03,
            "packages.radius": 0.06,
            "packages.minSlideRadius": 0.04,
            "seed": 7,
        },
    ),
    # One stage in OpenFOAM's wind round the cube (under 20 000 cells, 30 iterations).
    "windy": ("cube", {**TINY_CUBE, "snowfall.stages": 1, "seed": 7}),
}


def answer(path: Path, name: str) -> tuple[list[dict[str, float]], np.ndarray]:
    """(each stage's volumes, the last stage's depth raster) of one reference case."""
    scene, overrides = CASES[name]
    case = make_case(path / name, scene, overrides)
    stages = run_case(case, show_progress=False)["stages"]
    last = case / "snow" / f"stage_{stages[-1]['stage']:04d}" / "depth.vti"
    return [s["volume"] for s in stages], np.asarray(pv.read(last).point_data["depth"])


@pytest.mark.parametrize("name", ["windless", pytest.param("windy", marks=pytest.mark.cfd)])
def test_fixed_seed_run_gives_the_reference(tmp_path, name):
    volumes, depth = answer(tmp_path, name)
    stored = json.loads((REFERENCES / f"{name}.json").read_text())
    assert len(volumes) == len(stored)
    for got, want in zip(volumes, stored, strict=True):
        assert sorted(got) == sorted(want)
        for key, value in want.items():
            assert got[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    reference = np.load(REFERENCES / f"{name}.npz")["depth"]
    np.testing.assert_allclose(depth, reference, rtol=1e-12, atol=0)


def write_references(work: Path) -> None:
    REFERENCES.mkdir(parents=True, exist_ok=True)
    for name in sorted(CASES):
        volumes, depth = answer(work, name)
        (REFERENCES / f"{name}.json").write_text(json.dumps(volumes, indent=1) + "\n")
        np.savez_compressed(REFERENCES / f"{name}.npz", depth=depth)
        print(f"wrote {name}: {len(volumes)} stages, depth raster {depth.shape}")


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as scratch:
        write_references(Path(scratch))
    sys.exit(0)
