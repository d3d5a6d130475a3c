"""The stage loop with OpenFOAM: the wind solved, then reused while the surface moved less than
the tolerance, the outputs, the pictures."""

import re

import imageio
import numpy as np
import pytest
import pyvista as pv

from coupler.loop.stages import run_case
from coupler.output.render import render_case
from tests.helpers.cases import TINY_CUBE
from tests.helpers.volumes import closes


@pytest.mark.cfd
def test_windy_case_solves_the_wind_then_reuses_it_while_the_snow_stays_within_tolerance(
    case_factory,
):
    """Stage 0 meshes and solves; stage 1 reuses that wind because the surface moved less
    than remeshTolerance × the surface cell, and says so with both figures."""
    # Surface cell 0.7 m / 2 = 0.35 m; with remeshTolerance 1 the wind is re-solved past
    # 0.35 m. Stage 0's 2 cm of snow (8 cm packages, piled at the cube) moved it 0.157 m
    # (measured), so the decision is
    # far from the limit and small changes to the deposits do not flip it.
    case = case_factory("cube", **TINY_CUBE, **{"wind.remeshTolerance": 1.0})
    stats = run_case(case, show_progress=False)
    first, second = stats["stages"]
    assert first["remeshed"] is True and first["windReason"] == "first solve"
    assert 1000 < first["cells"] <= 20000 and first["seconds"]["cfd"] > 0
    reason = re.fullmatch(r"surface moved (\S+) m ≤ (\S+) m: wind reused", second["windReason"])
    assert second["remeshed"] is False and reason, second["windReason"]
    moved, limit = float(reason[1]), float(reason[2])
    assert limit == pytest.approx(0.35) and 0.0 < moved <= 0.5 * limit
    assert second["windStage"] == 0 and second["cells"] == first["cells"]
    assert second["seconds"]["cfd"] == 0.0 and second["seconds"]["sample"] == 0.0
    for entry in stats["stages"]:
        assert closes(entry["volume"]) < 1e-3
        stage = case / "snow" / f"stage_{entry['stage']:04d}"
        wind = pv.read(stage / "wind.vti")
        speed = np.linalg.norm(wind.point_data["U"], axis=1)
        assert speed.max() > 0.5 * 3.0 and np.isfinite(speed).all()
        assert pv.read(stage / "surface.vtp").n_cells > 0
    # The reused wind is stage 0's, sample for sample, and case.foam still opens one time
    # per stage (the reused time links the solved one).
    winds = [pv.read(case / "snow" / f"stage_{s:04d}" / "wind.vti").point_data["U"] for s in (0, 1)]
    np.testing.assert_array_equal(winds[0], winds[1])
    reader = pv.POpenFOAMReader(case / "case.foam")
    assert [int(t) for t in reader.time_values if t > 0] == [1, 2]

    # Pictures: the scene, the depth map, the roof loads and streamlines of the first and last
    # stage.
    pngs = render_case(case)
    assert sorted(p.name for p in pngs) == [
        "depth.png",
        "loads.png",
        "scene.png",
        "wind_first.png",
        "wind_last.png",
    ]
    for png in pngs:
        image = imageio.v3.imread(png)
        assert image.shape[0] >= 600 and image[..., :3].std() > 10, f"{png.name} looks blank"
