"""Snowflakes in a transient wind: pisoFoam advanced frame by frame, its times consumed."""

import pytest

from coupler.flakes.animate import run_flakes
from tests.helpers.cases import fake_bare_stage


@pytest.mark.cfd
def test_transient_wind_gives_one_field_per_frame(case_factory):
    """pisoFoam on a coarse cube case (< 20k cells, <= 50 steps), one field per frame."""
    case = case_factory(
        "cube",
        **{
            "wind.cellSize": 0.7,
            "wind.surfaceLevel": [1, 1],
            "wind.sampleSpacing": 0.1,
            "levelSet.voxelSize": 0.04,
            "packages.radius": 0.08,
            "packages.minSlideRadius": 0.04,
        },
    )
    fake_bare_stage(case)
    summary = run_flakes(case, frames=4, fps=10.0, count=300, show_progress=False)
    wind = summary["wind"]
    assert wind["mode"] == "transient" and wind["cells"] < 20000
    assert wind["stepsPerFrame"] * 4 <= 50
    assert summary["counters"]["frames"] == 4
    log = (case / "flakes" / "wind" / "log.pisoFoam").read_text()
    steps = [line for line in log.splitlines() if line.startswith("Time = ")]
    assert len(steps) == wind["stepsPerFrame"] * 4  # ran exactly to the last frame
    times = []
    for p in (case / "flakes" / "wind").iterdir():
        try:
            times.append(float(p.name))
        except ValueError:
            continue
    assert times == [0.0]  # every consumed time was deleted: disk stays flat in frames
