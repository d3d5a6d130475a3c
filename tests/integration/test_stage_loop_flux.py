"""The stage loop with the flux deposition: a windless run writes the stage's Monte-Carlo
error (``error`` in stats.json, ``depthError`` in depth.vti) and its volumes close."""

import numpy as np
import pyvista as pv

from coupler.loop.stages import run_case
from tests.helpers.cases import make_case
from tests.helpers.volumes import closes


def test_flux_run_writes_its_error(tmp_path):
    overrides = {
        "snowfall.stages": 1,
        "snowfall.depth": 0.05,
        "snowfall.targetError": 0.0,
        "levelSet.voxelSize": 0.03,
        "packages.radius": 0.06,
        "packages.minSlideRadius": 0.04,
        "packages.deposition": "flux",
        "packages.count": 4000,
        "seed": 7,
    }
    case = make_case(tmp_path / "flux", "overhang", overrides)
    stage = run_case(case, show_progress=False)["stages"][-1]
    assert closes(stage["volume"]) < 1e-3
    error = stage["error"]
    assert error["batches"] == 4 and error["subSteps"] >= 4 and error["cells"] > 0
    # 4000 packages: a 1 m cell holds hundreds, so its relative error is a few per cent.
    assert 0.0 < error["relative"] < 0.5
    raster = pv.read(case / "snow" / f"stage_{stage['stage']:04d}" / "depth.vti")
    depth = np.asarray(raster.point_data["depth"])
    sigma = np.asarray(raster.point_data["depthError"])
    assert sigma.shape == depth.shape and (sigma >= 0).all()
    # Where snow lies the batches disagree somewhat, so its error is not zero (the raster's
    # point-wise error, at the kernel's scale, is far larger than the 1 m cells').
    covered = depth > 0.5 * depth.max()
    assert covered.any() and (sigma[covered] > 0).mean() > 0.9
