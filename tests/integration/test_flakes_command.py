"""`snowdrift flakes` on a finished windless case: frames, templates, pictures, a frozen wind."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import pyvista as pv

from coupler.flakes.animate import run_flakes


@pytest.fixture
def snowy_flat_case(case_factory):
    from coupler.loop.stages import run_case

    case = case_factory(
        "flat",
        **{
            "snowfall.stages": 1,
            "snowfall.depth": 0.02,
            "levelSet.voxelSize": 0.03,
            "packages.radius": 0.06,
            "packages.minSlideRadius": 0.04,
        },
    )
    run_case(case, show_progress=False)
    return case


def test_flakes_command_writes_the_outputs(snowy_flat_case):
    case = snowy_flat_case
    summary = run_flakes(
        case, frames=4, fps=24.0, count=500, seed=3, merged=True, show_progress=False
    )
    out = case / "flakes"
    assert summary["wind"]["mode"] == "still"
    on_disk = json.loads((out / "flakes.json").read_text())
    assert on_disk["wind"]["mode"] == "still" and on_disk["frames"] == 4
    templates = pv.read(out / "templates.vtp")
    assert set(np.unique(templates.cell_data["template"])) == set(range(256))
    series = ET.parse(out / "flakes.pvd").getroot().find("Collection")
    files = [d.get("file") for d in series]
    assert files == [f"frame_{k:04d}.vtp" for k in range(4)]
    for k in range(4):
        frame = pv.read(out / f"frame_{k:04d}.vtp")
        assert frame.n_points == 500
        for name, width in (("orientation", 4), ("rotation", 3), ("velocity", 3)):
            assert frame.point_data[name].shape == (500, width)
        assert frame.point_data["template"].max() <= 255
        assert 0.5 <= frame.point_data["scale"].min() <= frame.point_data["scale"].max() <= 1.5
        q = frame.point_data["orientation"]
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
        merged = pv.read(out / f"merged_{k:04d}.vtp")
        assert set(np.unique(merged.cell_data["flake"])) == set(range(500))
        # a merged flake sits at its point, no farther than 1.5 mean radii (+ float32 slack)
        centre = frame.points[merged.cell_data["flake"]]
        tri_pts = merged.points[merged.faces.reshape(-1, 4)[:, 1]]
        reach = np.linalg.norm(tri_pts - centre, axis=1)
        assert reach.max() <= 1.5 * summary["meanRadius"] * 1.001 + 1e-5


def test_render_flakes_writes_pngs_and_a_gif(snowy_flat_case):
    from coupler.flakes.render import render_flakes

    run_flakes(snowy_flat_case, frames=3, fps=10.0, count=200, show_progress=False)
    written = render_flakes(snowy_flat_case, size=(320, 200))
    pngs = [p for p in written if p.suffix == ".png"]
    assert len(pngs) == 3 and all(p.stat().st_size > 1000 for p in pngs)
    assert (snowy_flat_case / "render" / "flakes.gif").is_file()


def test_frozen_wind_is_the_steady_field_and_is_reported(snowy_flat_case):
    from foamlib import FoamFile

    from coupler.wind.sample import SampledWind, write_wind_vti

    case = snowy_flat_case
    with FoamFile(case / "constant" / "snowProperties") as props:
        props["wind"]["solver"] = "simpleFoam"
        props["wind"]["speed"] = 3.0
    shape = (13, 13, 9)
    velocity = np.zeros((*shape, 3), np.float32)
    velocity[..., 1] = 2.0  # a uniform 2 m/s along +y, unlike the global profile (+x)
    write_wind_vti(
        SampledWind(
            velocity,
            np.zeros(shape, np.float32),
            np.ones(shape, np.uint8),
            (-1.5, -1.5, 0.0),
            (0.25, 0.25, 0.25),
        ),
        case / "snow" / "stage_0000" / "wind.vti",
    )
    summary = run_flakes(case, frames=6, fps=10.0, count=300, frozen=True, show_progress=False)
    assert summary["wind"]["mode"] == "frozen"
    assert json.loads((case / "flakes" / "flakes.json").read_text())["wind"]["mode"] == "frozen"
    v = pv.read(case / "flakes" / "frame_0005.vtp").point_data["velocity"]
    inside = np.abs(pv.read(case / "flakes" / "frame_0005.vtp").points[:, :2]).max(axis=1) < 1.2
    # flakes inside the sampled box drift with it: mean v_y near 2 m/s, v_x near 0
    assert abs(v[inside, 1].mean() - 2.0) < 0.3 and abs(v[inside, 0].mean()) < 0.3
