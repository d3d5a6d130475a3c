"""Roof loads and the roof-step report on a tiny windless `roof-step` case (seconds).

Windless, the snow falls straight down, so the load model must find the one step (high →
low: h = 3 m, l_u = 10 m, l_l = 12 m, the scene's geometry), put the codes beside it and
keep the snow's weight (the deposit is 1.5 voxels thick, so part of it is thinner than a
voxel).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from coupler.cli import main
from coupler.config import load_properties
from coupler.loop.stages import run_case
from coupler.output.codes import asce7_16_step, en1991_step
from coupler.output.load_table import object_areas, read_loads_csv
from coupler.output.loads import load_model, point_areas
from coupler.output.roofs import Roof, find_steps
from tests.helpers.cases import make_case

# Coarse and windless: 1 stage, ~1000 packages of 0.3 m on 0.2 m voxels.
TINY_STEP = {
    "wind.solver": "none",
    "wind.speed": 0.0,
    "snowfall.stages": 1,
    "snowfall.depth": 0.3,
    "snowfall.source.origin": [-14.0, -7.0, 10.0],
    "snowfall.source.u": [48.0, 0.0, 0.0],
    "snowfall.source.v": [0.0, 14.0, 0.0],
    "packages.radius": 0.3,
    "packages.minSlideRadius": 0.2,
    "levelSet.voxelSize": 0.2,
    "loads.groundSnowLoad": 1.0,
}


@pytest.fixture(scope="module")
def step_case(tmp_path_factory) -> Path:
    case = make_case(tmp_path_factory.mktemp("loads") / "step", "roof-step", TINY_STEP)
    run_case(case, show_progress=False)
    return case


def test_surface_carries_load_and_mu(step_case):
    props = load_properties(step_case)
    surface = pv.read(step_case / "snow" / "stage_0000" / "surface.vtp")
    for name in ("load", "mu", "loadDepth", "object"):
        assert name in surface.point_data
    depth = np.asarray(surface.point_data["loadDepth"], dtype=float)
    load = np.asarray(surface.point_data["load"], dtype=float)
    # load = ρ g d in kPa with ρ = 150 kg/m³, g = 9.81 m/s²; μ = load / (1·1·1·p_g), p_g = 1 kPa.
    assert props.loads.snow_density == 150.0
    np.testing.assert_allclose(load, 150.0 * 9.81 * depth / 1000.0, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(surface.point_data["mu"], load / 1.0, rtol=1e-5, atol=1e-7)
    owner = np.asarray(surface.point_data["object"])
    assert set(np.unique(owner)) == {-1, 0, 1, 2}  # not counted, ground, high, low
    # Each point's snow rests on its object: at the ground's top (z = 0) or on the roofs
    # (z = 6, 3 m) within a voxel (0.2 m). Ambiguous only at a wall's foot, where the snow
    # below meets the wall: left out within a voxel of the walls (the buildings span
    # x 0-10-22 m, |y| <= 6 m), below the roof above.
    points = np.asarray(surface.points)
    base_z = points[:, 2] - depth
    x, y, z_top = points[:, 0], points[:, 1], points[:, 2]
    outer = (np.abs(np.abs(y) - 6.0) < 0.2) | (np.abs(x) < 0.2) | (np.abs(x - 22.0) < 0.2)
    step = np.abs(x - 10.0) < 0.2  # the high building's wall above the low roof
    foot = (outer & (z_top < 3.0)) | (step & (z_top < 6.0))
    for k, z in ((0, 0.0), (1, 6.0), (2, 3.0)):
        mine = (owner == k) & ~foot
        assert mine.sum() > 1000
        assert np.all(np.abs(base_z[mine] - z) < 0.2), k
    # On the middle of the high roof the traced thickness equals the core's column depth
    # (depth.vti, bilinear): there the column holds only the roof's snow. Tolerance: one
    # voxel (0.2 m) of level-set resolution averaged over ≥ 100 points, so a quarter voxel.
    p = np.asarray(surface.points)
    middle = (owner == 1) & (np.abs(p[:, 0] - 5) < 3) & (np.abs(p[:, 1]) < 3)
    assert middle.sum() >= 100
    column = np.asarray(surface.point_data["depth"], dtype=float)[middle]
    assert depth[middle].mean() == pytest.approx(column.mean(), abs=0.05)


def test_loads_keep_the_snow_weight(step_case):
    # The loads' weight, Σ area × mean load over the objects of loads.csv, is the weight of
    # the snow on the depth raster: the same columns, split by the object the snow rests on.
    # Tolerance 1e-3: loads.csv keeps 4 significant digits.
    raster = pv.read(step_case / "snow" / "stage_0000" / "depth.vti")
    rows = read_loads_csv(step_case / "snow" / "stage_0000" / "loads.csv")[:3]
    weight = sum(float(r["area_m2"]) * float(r["mean_load_kPa"]) for r in rows)
    g = 150.0 * 9.81 / 1000.0  # kN/m³
    cell = raster.spacing[0] * raster.spacing[1]
    assert weight == pytest.approx(g * np.sum(raster.point_data["depth"]) * cell, rel=1e-3)
    columns = np.asarray(raster.point_data["objectDepth"]).reshape(raster.n_points, 3)
    np.testing.assert_allclose(columns.sum(axis=1), raster.point_data["depth"], atol=1e-5)
    # And it is the weight of the snow the packages brought down, the volume the stage
    # conserves: within 5 %, the accuracy to which a per-package deposit of about two voxels
    # holds its volume in the level set (docs/deposition.md: 3.75 % on a 2-voxel layer).
    volume = json.loads((step_case / "snow" / "stats.json").read_text())["stages"][0]["volume"]
    assert weight == pytest.approx(g * volume["deposited"], rel=0.05)
    # The snow-only mesh misses what the columns hold: where a layer is thinner than about a
    # voxel it has no surface, so its points' loads sum to less (here 17 % less).
    surface = pv.read(step_case / "snow" / "stage_0000" / "surface.vtp")
    on_mesh = float(np.sum(point_areas(surface) * np.asarray(surface.point_data["load"])))
    assert on_mesh < weight


def test_loads_csv_per_object(step_case):
    rows = {r["object"]: r for r in read_loads_csv(step_case / "snow/stage_0000/loads.csv")}
    assert list(rows) == ["ground", "high", "low", "undisturbed ground", "code ground load"]
    model = load_model(step_case, load_properties(step_case))
    # Roof areas are the boxes' tops exactly: 10 × 12 and 12 × 12 m².
    assert float(rows["high"]["area_m2"]) == pytest.approx(120.0, rel=1e-3)
    assert float(rows["low"]["area_m2"]) == pytest.approx(144.0, rel=1e-3)
    assert object_areas(model)[0] == pytest.approx(65 * 24 - 120 - 144, rel=1e-3)
    for name in ("high", "low"):
        row = rows[name]
        assert float(row["mean_mu"]) == pytest.approx(float(row["mean_load_kPa"]) / 1.0, rel=1e-3)
        assert float(row["max_load_kPa"]) >= float(row["mean_load_kPa"]) > 0
    # The drift columns are filled on the lower roof of the step only.
    assert rows["low"]["drift_height_m"] != "" and rows["high"]["drift_height_m"] == ""
    # Windless, the roofs and the open ground upwind carry the same snow: the same mean
    # load within 10 % (0.3 m packages make the deposit patchy at the scale of a package; over
    # a roof of 120 m² that averages out to a few per cent: 3 % measured).
    ground = float(rows["undisturbed ground"]["mean_load_kPa"])
    assert float(rows["undisturbed ground"]["area_m2"]) > 10.0
    for name in ("high", "low"):
        assert float(rows[name]["mean_load_kPa"]) == pytest.approx(ground, rel=0.10)
    assert float(rows["code ground load"]["mean_load_kPa"]) == 1.0


def test_report_finds_the_step_and_puts_the_codes_beside_it(step_case):
    assert main(["report", str(step_case)]) == 0
    out = step_case / "report"
    assert (out / "step_1.png").stat().st_size > 10_000
    assert not (out / "step_2.png").exists()
    text = (out / "report.md").read_text()
    assert "high → low" in text and "ASCE 7-22" in text and "absent" in text
    with open(out / "report.csv", newline="") as f:
        rows = {r["quantity"]: r for r in csv.DictReader(f)}
    assert float(rows["step height h"]["simulated"]) == pytest.approx(3.0, abs=1e-3)
    assert float(rows["upper roof length l_u (b1)"]["simulated"]) == pytest.approx(10.0, abs=1e-3)
    assert float(rows["lower roof length (b2)"]["simulated"]) == pytest.approx(12.0, abs=1e-3)
    asce, en = asce7_16_step(10.0, 12.0, 3.0, 1.0), en1991_step(10.0, 12.0, 3.0, 1.0)
    assert float(rows["drift height"]["asce7_16"]) == pytest.approx(asce.drift_height, rel=1e-3)
    assert float(rows["peak load at the step"]["asce7_16"]) == pytest.approx(
        asce.peak_load, rel=1e-3
    )
    assert float(rows["peak μ at the step"]["en1991_1_3"]) == pytest.approx(en.mu_2, rel=1e-3)
    assert float(rows["drift length"]["en1991_1_3"]) == pytest.approx(6.0, rel=1e-3)
    # Windless there is no drift: the simulated surcharge is far below the codes'.
    assert float(rows["simulated / code surcharge"]["asce7_16"]) < 0.5


def test_render_writes_a_load_picture(step_case):
    from coupler.output.render import render_loads

    out = render_loads(step_case, 0, step_case / "loads.png")
    assert out is not None and out.stat().st_size > 10_000


def _roof(name: str, x0: float, x1: float, y0: float, y1: float, z: float) -> Roof:
    x, y = np.meshgrid(np.linspace(x0, x1, 5), np.linspace(y0, y1, 5))
    return Roof(name, z, (x1 - x0) * (y1 - y0), np.column_stack([x.ravel(), y.ravel()]))


def test_find_steps_geometry():
    high, low = _roof("a", 0, 10, -6, 6, 6.0), _roof("b", 10.5, 22, -6, 6, 3.0)
    (step,) = find_steps([low, high], gap=1.0)
    assert (step.upper.object, step.lower.object) == ("a", "b")
    assert step.height == 3.0
    assert step.upper_length == pytest.approx(10.0) and step.lower_length == pytest.approx(12.0)
    np.testing.assert_allclose(np.abs(step.normal), [1.0, 0.0], atol=1e-9)
    assert step.edge[1] - step.edge[0] == pytest.approx(12.0)
    assert find_steps([high, low], gap=0.4) == []  # 0.5 m apart: not neighbours
    assert find_steps([high, _roof("c", 10, 22, -6, 6, 5.6)]) == []  # 0.4 m ≤ 0.5 m: no step
    assert find_steps([high, _roof("d", 10, 20, 6, 16, 3.0)]) == []  # a corner only
    assert math.isclose(find_steps([high, _roof("e", -8, 0, -6, 6, 3.0)])[0].lower_length, 8.0)
