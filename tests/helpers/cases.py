"""Test cases from the built-in scenes: written and edited as a user would, test-sized."""

from pathlib import Path

from coupler.case.layout import stage_dir
from coupler.case.scenes import write_scene
from coupler.config import edit_properties, load_properties
from coupler.output.files import write_json

# The `cube` scene with OpenFOAM at its smallest: 0.7 m cells with surfaceLevel (1 1) and 30
# iterations (under 20 000 cells), 2 cm of snow in each of two stages.
TINY_CUBE = {
    "snowfall.stages": 2,
    "snowfall.depth": 0.02,
    "snowfall.source.origin": [-4.0, -2.0, 1.6],
    "snowfall.source.u": [6.0, 0.0, 0.0],
    "snowfall.source.v": [0.0, 4.0, 0.0],
    "levelSet.voxelSize": 0.04,
    "packages.radius": 0.08,
    "packages.minSlideRadius": 0.05,
    "wind.cellSize": 0.7,
    "wind.surfaceLevel": [1, 1],
    "wind.iterations": 30,
    "wind.sampleSpacing": 0.1,
}


# The windless scenes at test size: 3 cm voxels, 2 cm of snow in each of two stages (seconds).
TINY_FLAT = {
    "snowfall.stages": 2,
    "snowfall.depth": 0.02,
    "levelSet.voxelSize": 0.03,
    "packages.radius": 0.06,
    "packages.minSlideRadius": 0.04,
}


def make_case(path: Path, scene: str, overrides: dict) -> Path:
    """Write a built-in scene, then edit its snowProperties as a user would (foamlib)."""
    write_scene(path, scene)
    edit_properties(path, overrides)
    return path


def fake_bare_stage(case: Path) -> None:
    """Stage 0 as if it had run and left no snow: the scene's level sets and a stats.json
    naming it, which is what `snowdrift flakes` starts from, without running the stage loop."""
    from coupler.loop.core import build_scene  # the stage loop's imports only where needed

    scene = build_scene(case, load_properties(case))
    stage = stage_dir(case, 0)
    stage.mkdir(parents=True)
    scene.save(str(stage / "snow.vdb"))
    write_json(case / "snow" / "stats.json", {"case": case.name, "stages": [{"stage": 0}]})
