"""Erosion in the stage loop with OpenFOAM friction velocities: the books close, a threshold
above every u* changes nothing, and a wind schedule erodes where the new wind blows."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

from coupler.loop.stages import run_case
from coupler.wind.friction import read_friction
from tests.helpers.cases import TINY_CUBE
from tests.helpers.volumes import closes


def depth_of(case, stage: int) -> np.ndarray:
    return np.asarray(pv.read(case / "snow" / f"stage_{stage:04d}" / "depth.vti")["depth"])


@pytest.mark.cfd
def test_stage_loop_erosion_closes_and_threshold_above_every_ustar_changes_nothing(
    case_factory,
):
    off = run_case(case_factory("cube", name="off", **TINY_CUBE), show_progress=False)
    high = case_factory(
        "cube",
        name="high",
        **TINY_CUBE,
        **{
            "snowfall.erosion.enabled": True,
            "snowfall.erosion.uStarThreshold": 10.0,
            "snowfall.erosion.deposition": "threshold",
        },
    )
    high_stats = run_case(high, show_progress=False)
    # The Tominaga law settles 1 − u*²/u*t² of what lands: with u*t far above u* nearly all,
    # so nearly no landing hops and the volumes stay the no-erosion run's (not bit for bit:
    # each landing draws whether it settles).
    tominaga = case_factory(
        "cube",
        name="tominaga",
        **TINY_CUBE,
        **{"snowfall.erosion.enabled": True, "snowfall.erosion.uStarThreshold": 10.0},
    )
    tominaga_stats = run_case(tominaga, show_progress=False)
    for a, b in zip(off["stages"], tominaga_stats["stages"], strict=True):
        assert b["erosion"]["hops"] <= 1e-3 * b["collisions"] + 5
        assert b["volume"]["deposited"] == pytest.approx(a["volume"]["deposited"], rel=0.01)
    on = case_factory(
        "cube",
        name="on",
        **TINY_CUBE,
        **{
            "snowfall.erosion.enabled": True,
            "snowfall.erosion.uStarThreshold": 0.1,
            "snowfall.erosion.A": 0.02,
        },
    )
    on_stats = run_case(on, show_progress=False)
    for a, b in zip(off["stages"], high_stats["stages"], strict=True):
        assert b["erosion"]["erodingFaces"] == 0 and b["erosion"]["maxUStar"] < 10.0
        assert a["volume"] == b["volume"]
    for stage in range(2):
        np.testing.assert_array_equal(depth_of(high, stage), depth_of(high.parent / "off", stage))
    eroded = 0.0
    for entry in on_stats["stages"]:
        v = entry["volume"]
        # The books must close to 1e-3 in any run; measured 2.7e-5 here with the repose
        # relaxation, so 1e-4 catches a leak well below the general bound.
        assert closes(v) < 1e-4
        assert v["eroded"] == pytest.approx(entry["erosion"]["volume"], rel=1e-12)
        assert v["levelSet"] == pytest.approx(v["deposited"] - v["eroded"], abs=0.05 * v["emitted"])
        eroded += v["eroded"]
    assert eroded > 0.0
    for stage in range(2):
        assert depth_of(on, stage).min() >= 0.0


def nearest(sites: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Index of the nearest of ``sites`` (N, 2) for each of ``queries`` (M, 2), brute force."""
    out = np.empty(len(queries), dtype=np.int64)
    for a in range(0, len(queries), 2048):
        d = ((queries[a : a + 2048, None, :] - sites[None, :, :]) ** 2).sum(axis=-1)
        out[a : a + 2048] = d.argmin(axis=1)
    return out


def low_friction(case, stage: int):
    """Centres (x, y) and u* of the wall faces within 0.3 m of the ground, stage ``stage``."""
    faces = read_friction(case, str(stage + 1))
    low = faces.centres[:, 2] < 0.3
    return faces.centres[low, :2], faces.u_star[low]


@pytest.mark.cfd
def test_wind_schedule_resolves_each_new_direction_and_erodes_where_it_blows(case_factory):
    """windSchedule with CFD: stage 1's wind turns from +x to +y. Its box and inlet are made
    for +y and solved cold (never the +x wind), its friction pattern is stage 0's rotated by
    90°, and erosion takes the snow stage 0 left where the *new* wind exceeds u*t."""
    u_t = 0.12  # the tiny mesh's open-ground u* is ~0.145 m/s, ~0.06-0.10 in the wake
    case = case_factory(
        "cube",
        **TINY_CUBE,
        **{
            "snowfall.windSchedule": [
                {"speed": 3.0, "direction": [1.0, 0.0, 0.0]},
                {"speed": 3.0, "direction": [0.0, 1.0, 0.0]},
            ],
            "snowfall.erosion.enabled": True,
            "snowfall.erosion.uStarThreshold": u_t,
            "snowfall.erosion.A": 0.02,  # ~30× the default, so one tiny stage erodes cm
        },
    )
    first, second = run_case(case, show_progress=False)["stages"]
    assert first["windReason"] == "first solve"
    assert second["remeshed"] is True and second["windStage"] == 1
    assert second["windReason"].startswith("wind changed: 3 m/s (1 0 0) → 3 m/s (0 1 0)")
    assert "domain box" in second["windReason"]
    assert second["windDirection"] == [0.0, 1.0, 0.0]
    assert not (case / "wind" / "stage_0001" / "log.mapFields").exists()  # cold start
    assert (case / "wind" / "stage_0000" / "log.simpleFoam").is_file()

    # The CFD box follows the wind: 15 H of downstream padding along +y instead of +x
    # (H = 1.08 m, the cube plus a voxel band; ground edges at ±5 m; 0.7 m cells).
    reader = pv.POpenFOAMReader(case / "case.foam")
    extents = []
    for t in (1.0, 2.0):
        reader.set_active_time_value(t)
        extents.append(np.asarray(reader.read()["internalMesh"].bounds))
    for (xlo, xhi, ylo, yhi, _, _), (downstream, side) in zip(
        extents, (("x", "y"), ("y", "x")), strict=True
    ):
        span = {"x": (xlo, xhi), "y": (ylo, yhi)}
        assert span[downstream][1] - 5.0 == pytest.approx(15 * 1.08, abs=0.8)
        assert span[downstream][0] + 5.0 == pytest.approx(-5 * 1.08, abs=0.8)
        assert span[side][1] - 5.0 == pytest.approx(5 * 1.08, abs=0.8)

    # Mean sampled wind direction: the schedule's, within 3°.
    for entry, expected in ((first, 0.0), (second, 90.0)):
        wind = pv.read(case / "snow" / f"stage_{entry['stage']:04d}" / "wind.vti")
        u = np.asarray(wind.point_data["U"])[np.asarray(wind.point_data["fluid_mask"]) > 0]
        mean = u.mean(axis=0)
        assert np.degrees(np.arctan2(mean[1], mean[0])) == pytest.approx(expected, abs=3.0)
        assert np.linalg.norm(mean[:2]) > 0.5 * 3.0

    # Ground friction near the cube: stage 1's is stage 0's turned by 90° (the wake moved
    # from +x to +y). Measured on this mesh: r = 0.87 rotated against -0.26 unrotated.
    raster = pv.read(case / "snow" / "stage_0000" / "depth.vti")
    xy = np.asarray(raster.points)[:, :2]
    ring = (np.abs(xy).max(axis=1) < 3.0) & (np.hypot(xy[:, 0], xy[:, 1]) > 0.6)
    c0, u0 = low_friction(case, 0)
    c1, u1 = low_friction(case, 1)
    at1 = u1[nearest(c1, xy[ring])]
    turned = u0[nearest(c0, np.column_stack([xy[ring, 1], -xy[ring, 0]]))]  # u0(R⁻¹ p)
    unturned = u0[nearest(c0, xy[ring])]
    r_turned = np.corrcoef(at1, turned)[0, 1]
    r_unturned = np.corrcoef(at1, unturned)[0, 1]
    assert r_turned > 0.7 and r_turned > r_unturned + 0.3, (r_turned, r_unturned)

    # The snow stage 0 left is re-shaped: stage 1 erodes it, and where its depth dropped by
    # more than half a voxel (deposition adds; the repose relaxation only trims steep faces),
    # the new wind's u* exceeds u*t. Stage 0 left snow only in its wake (nothing settles where
    # u* > u*t), so the eroded region is small: measured 80 raster points.
    assert second["volume"]["eroded"] > 0.01 * second["volume"]["emitted"]
    d0, d1 = depth_of(case, 0), depth_of(case, 1)
    dropped = d1 < d0 - 0.5 * TINY_CUBE["levelSet.voxelSize"]
    assert dropped.sum() > 40
    share = np.mean(u1[nearest(c1, xy[dropped])] > u_t)
    # Measured 0.66 (0.94 before saltation and the repose relaxation, which trims steep snow
    # wherever the wind blows): most of what dropped lies where the new wind scours.
    assert share > 0.55, share
