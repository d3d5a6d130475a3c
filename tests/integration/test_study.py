"""Studies: the study dictionary, members turned to their wind, the Dask runner and the maps."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from coupler.study.combine import (
    combine,
    load_factors,
    member_depth,
    roof_masks,
    roof_rows,
    write_results,
)
from coupler.study.dictionary import STUDY_DICT, Sector, StudyError, load_study
from coupler.study.hosts import HOSTFILE_VARIABLE, hostfile_env, read_hostfile
from coupler.study.members import (
    Member,
    prepare_members,
    scene_centre,
    sector_edits,
)
from coupler.study.project import (
    edit_properties,
    foam_env,
    install_template,
    load_properties,
    mpirun_prefix,
    write_scene,
)
from coupler.study.runner import local_workers, run_study
from tests.helpers.cases import TINY_CUBE

# Tiny flat members: ~350 packages in one stage, no wind (a few seconds each).
TINY_FLAT = {
    "snowfall.stages": 1,
    "snowfall.depth": 0.05,
    "packages.radius": 0.06,
    "packages.minSlideRadius": 0.03,
    "levelSet.voxelSize": 0.03,
}
# Tiny cube members: ~12k CFD cells, 30 iterations, one stage of a few hundred packages.
CUBE_TINY = {**TINY_CUBE, "snowfall.stages": 1}


def make_study(path: Path, scene: str, overrides: dict, study: str) -> Path:
    write_scene(path, scene)
    install_template(path)
    edit_properties(path, overrides)
    (path / STUDY_DICT).parent.mkdir(parents=True, exist_ok=True)
    (path / STUDY_DICT).write_text(f"FoamFile {{ class dictionary; object studyDict; }}\n{study}")
    return path


# --- the study dictionary -------------------------------------------------------------


def test_wind_rose_inline_and_csv_give_the_same_sectors(tmp_path):
    inline = tmp_path / "inline"
    (inline / "system").mkdir(parents=True)
    (inline / STUDY_DICT).write_text("windRose ((270 3 30) (0 4 10)); seeds (1 2);")
    csv = tmp_path / "csv"
    (csv / "system").mkdir(parents=True)
    (csv / STUDY_DICT).write_text('windRose "rose.csv";')
    (csv / "rose.csv").write_text("direction,speed,hours\n270,3,30\n0,4,10\n")
    a, b = load_study(inline), load_study(csv)
    assert a.sectors == b.sectors == (Sector(270.0, 3.0, 30.0), Sector(0.0, 4.0, 10.0))
    assert a.shares() == [0.75, 0.25]
    assert a.seeds == (1, 2) and b.seeds == () and list(a.variants) == ["base"]
    # Meteorological convention: from the west the air moves east (+x), from the north -y.
    assert a.sectors[0].direction == (1.0, 0.0, 0.0)
    assert a.sectors[1].direction == (0.0, -1.0, 0.0)


@pytest.mark.parametrize(
    "text, names",
    [
        ("windRose ((400 3 1));", "windRose[0].direction"),
        ("windRose ((90 3 0));", "windRose[0].hours"),
        ("windRose ((90 3 1) (90 2 1));", "appears twice"),
        ("seeds (1 1);", "seeds"),
        ("sedes (1 2);", "sedes: unknown key"),
        ('windRose "missing.csv";', "missing.csv not found"),
        ("variants { base 3; }", "variants.base"),
    ],
)
def test_bad_study_dictionary_names_the_key(tmp_path, text, names):
    (tmp_path / "system").mkdir()
    (tmp_path / STUDY_DICT).write_text(text)
    with pytest.raises(StudyError, match="studyDict") as error:
        load_study(tmp_path)
    assert names in str(error.value)


def test_csv_with_a_wrong_header_says_which_header(tmp_path):
    (tmp_path / "system").mkdir()
    (tmp_path / STUDY_DICT).write_text('windRose "rose.csv";')
    (tmp_path / "rose.csv").write_text("bearing,speed,hours\n270,3,30\n")
    with pytest.raises(StudyError, match="expected direction,speed,hours"):
        load_study(tmp_path)


# --- members --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cube_study(tmp_path_factory):
    study = tmp_path_factory.mktemp("cube") / "study"
    return make_study(
        study,
        "cube",
        {},
        "windRose ((270 3 40) (0 3 20) (90 3 20) (180 3 20)); seeds (1 2);\n"
        "variants { base {} heavy { snowfall { depth 0.1; } } }",
    )


def test_members_are_named_after_what_varies_and_turned_upwind(cube_study):
    members = prepare_members(cube_study)
    names = [m.name for m in members]
    assert len(names) == 16 and len(set(names)) == 16
    assert names[:3] == ["dir270_seed1_base", "dir270_seed2_base", "dir000_seed1_base"]
    base = load_properties(cube_study)
    centre = np.array(scene_centre(cube_study, base))
    for member in members:
        props = load_properties(member.path)  # an ordinary, valid case
        assert props.seed == member.seed
        assert props.snowfall.depth == (0.1 if member.variant == "heavy" else base.snowfall.depth)
        flow = np.array(member.sector.direction)
        assert np.allclose(props.wind.direction, flow)
        source = props.snowfall.source
        # A turn keeps the rectangle's size, and its middle stays as far upwind of the
        # scene centre as in the base case (4.5 - 6 = -1.5 m along +x, the base wind).
        assert source.area == pytest.approx(base.snowfall.source.area, rel=1e-9)
        middle = np.add(source.origin, np.add(source.u, source.v) / 2)[:2]
        assert float((middle - centre) @ flow[:2]) == pytest.approx(-1.5, abs=1e-6)
    shares = {m.name: m.share for m in members}
    assert shares["dir270_seed1_base"] == 0.4 and shares["dir090_seed2_heavy"] == 0.2


def test_members_are_kept_when_unchanged_and_refused_when_changed_after_a_run(cube_study):
    members = prepare_members(cube_study)
    first = members[0].path / "constant" / "snowProperties"
    stamp = first.stat().st_mtime_ns
    # A run edits the member's OpenFOAM dictionaries (the box, the inlet): still unchanged.
    block = members[0].path / "system" / "blockMeshDict"
    block.write_text(block.read_text() + "\n// edited by a run\n")
    prepare_members(cube_study)
    assert first.stat().st_mtime_ns == stamp  # unchanged inputs are not rewritten
    assert block.read_text().endswith("// edited by a run\n")
    # A member with results whose inputs the dictionary no longer gives is an error.
    (members[0].path / "snow").mkdir()
    (members[0].path / "snow" / "stats.json").write_text('{"stages": []}')
    edit_properties(cube_study, {"temperature": -4.0})
    try:
        with pytest.raises(StudyError, match="inputs differ.*Remove the member directory"):
            prepare_members(cube_study)
    finally:
        edit_properties(cube_study, {"temperature": -5.0})
        (members[0].path / "snow" / "stats.json").unlink()


def test_sector_edits_turn_the_source_about_the_scene_centre():
    props = load_properties_from_scene("houses")
    # Base wind +x (from 270°); from the north (0°) the flow is -y: a turn of -90°.
    edits = sector_edits(props, Sector(0.0, 4.0, 1.0), centre=(5.0, 0.0))
    assert edits["wind.direction"] == [0.0, -1.0, 0.0] and edits["wind.speed"] == 4.0
    # Origin (-65, -12) relative to the centre (-70, -12) turned by -90° is (-12, 70).
    assert edits["snowfall.source.origin"] == [5.0 - 12.0, 70.0, 6.0]
    assert edits["snowfall.source.u"] == [0.0, -80.0, 0.0]
    assert edits["snowfall.source.v"] == [24.0, 0.0, 0.0]


def load_properties_from_scene(name):
    from coupler.study.project import SCENES

    return SCENES[name]().properties


def test_a_variant_with_an_unknown_key_names_the_variant(tmp_path):
    study = make_study(tmp_path / "s", "flat", {}, "variants { odd { snowfal { depth 1; } } }")
    with pytest.raises(StudyError, match="variants.odd.*snowfal"):
        prepare_members(study)


def test_a_wind_rose_on_a_windless_case_is_refused(tmp_path):
    study = make_study(tmp_path / "s", "flat", {}, "windRose ((0 3 1) (90 3 1));")
    with pytest.raises(StudyError, match="wind.solver none"):
        prepare_members(study)


# --- the maps -------------------------------------------------------------------------


def test_frequency_weighted_map_is_the_hand_weighted_sum_and_envelope_the_maximum():
    rng = np.random.default_rng(3)
    sectors = [Sector(270.0, 3.0, 50.0), Sector(0.0, 3.0, 30.0), Sector(90.0, 3.0, 20.0)]
    members, rasters = [], {}
    for sector in sectors:
        for seed in (1, 2):
            name = f"{sector.bearing:g}_{seed}"
            members.append(Member(name, Path(name), "base", sector, seed, sector.hours / 100.0))
            rasters[name] = rng.random(500)
    maps = combine(members, rasters)
    by_hand = sum(
        (s.hours / 100.0) * 0.5 * (rasters[f"{s.bearing:g}_1"] + rasters[f"{s.bearing:g}_2"])
        for s in sectors
    )
    # Both are sums of six float64 terms in [0, 1]: rounding only.
    np.testing.assert_allclose(maps["weighted"], by_hand, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(maps["envelope"], np.max(list(rasters.values()), axis=0))
    per_seed = [
        sum((s.hours / 100.0) * rasters[f"{s.bearing:g}_{k}"] for s in sectors) for k in (1, 2)
    ]
    np.testing.assert_allclose(maps["std"], np.std(per_seed, axis=0, ddof=1), rtol=1e-12)
    np.testing.assert_allclose(
        maps["mean_dir000"], (rasters["0_1"] + rasters["0_2"]) / 2, rtol=1e-12
    )
    # The shares sum to 1: a uniform depth stays that depth (mass is conserved).
    uniform = combine(members, {m.name: np.full(4, 0.3) for m in members})
    np.testing.assert_allclose(uniform["weighted"], 0.3, rtol=1e-12)


def test_roofs_are_the_objects_upward_faces(tmp_path):
    case = tmp_path / "houses"
    write_scene(case, "houses")
    grid = pv.ImageData(dimensions=(401, 241, 1), spacing=(0.1, 0.1, 1.0))
    grid.origin = (-15.0, -12.0, 5.0)
    masks = roof_masks(case, grid)
    assert sorted(masks) == ["houses-1", "houses-2", "houses-3"]
    # West to east: x -6…-1 × y 2…7 (25 m²), x -6…0 × y -7…-2 (30 m²), x 4…9 × y -3…3
    # (30 m²), each ± one row of 0.1 m cells around its edge.
    areas = {name: mask.sum() * 0.01 for name, mask in masks.items()}
    assert areas["houses-1"] == pytest.approx(25.0, abs=1.1)
    assert areas["houses-2"] == pytest.approx(30.0, abs=1.2)
    assert areas["houses-3"] == pytest.approx(30.0, abs=1.2)
    assert not np.any(masks["houses-1"] & masks["houses-2"])


def test_roof_loads_are_density_times_gravity_times_depth(tmp_path):
    case = tmp_path / "houses"
    write_scene(case, "houses")
    install_template(case)
    edit_properties(case, {"loads.snowDensity": 200.0, "loads.groundSnowLoad": 1.5})
    kpa_per_m, reference = load_factors(case)
    assert kpa_per_m == pytest.approx(200.0 * 9.81 / 1000.0, rel=1e-12)  # the default gravity
    assert reference == pytest.approx(1.5)  # C_e = C_t = I_s = 1 by default
    depth = np.array([0.1, 0.3, 0.5])
    maps = {"weighted": depth, "std": 0 * depth, "envelope": 2 * depth}
    (row,) = roof_rows("base", maps, {"r": np.array([True, True, False])}, 1.0, (kpa_per_m, 1.5))
    assert row["weighted_mean_kPa"] == pytest.approx(kpa_per_m * 0.2, rel=1e-12)
    assert row["envelope_max_kPa"] == pytest.approx(kpa_per_m * 0.6, rel=1e-12)
    assert row["envelope_max_mu"] == pytest.approx(kpa_per_m * 0.6 / 1.5, rel=1e-12)


# --- cores and hosts ------------------------------------------------------------------


def test_local_cluster_never_oversubscribes_the_cores():
    assert local_workers(np=1, workers=None, cores=2) == 2
    assert local_workers(np=2, workers=None, cores=2) == 1
    assert local_workers(np=3, workers=None, cores=8) == 2
    assert local_workers(np=4, workers=None, cores=2) == 1  # one member: ranks share cores
    with pytest.raises(StudyError, match="oversubscribe.*--workers 2"):
        local_workers(np=1, workers=3, cores=2)


def test_hostfile_is_checked_and_reaches_mpirun(tmp_path):
    hosts = tmp_path / "hosts"
    hosts.write_text("# this machine, two ranks\nlocalhost slots=2\n")
    assert read_hostfile(hosts) == {"localhost": 2}
    env = hostfile_env(hosts, np=2)
    assert env == {HOSTFILE_VARIABLE: str(hosts.resolve())}
    with pytest.raises(StudyError, match="2 slot.*--np 3"):
        hostfile_env(hosts, np=3)
    (tmp_path / "bad").write_text("localhost slots=two\n")
    with pytest.raises(StudyError, match="line 1"):
        read_hostfile(tmp_path / "bad")
    (tmp_path / "twice").write_text("localhost slots=1\nlocalhost slots=1\n")
    with pytest.raises(StudyError, match="line 2: localhost is listed again"):
        read_hostfile(tmp_path / "twice")
    (tmp_path / "per-slot").write_text("localhost\nlocalhost\n")
    assert read_hostfile(tmp_path / "per-slot") == {"localhost": 2}
    # Open MPI takes the file from the environment: 2 ranks on its 2 localhost slots run,
    # while a file of 1 slot refuses 2 ranks (so the file is what mpirun used).
    cmd = [c for c in mpirun_prefix(2) if c != "--oversubscribe"] + ["hostname"]
    ok = subprocess.run(cmd, env={**foam_env(), **env}, capture_output=True, text=True)
    assert ok.returncode == 0 and len(ok.stdout.split()) == 2, ok.stderr
    (tmp_path / "one").write_text("localhost slots=1\n")
    one = {HOSTFILE_VARIABLE: str(tmp_path / "one")}
    refused = subprocess.run(cmd, env={**foam_env(), **one}, capture_output=True, text=True)
    assert refused.returncode != 0 and "slots" in refused.stdout + refused.stderr


# --- running --------------------------------------------------------------------------


def _stats_stages(case: Path) -> int:
    path = case / "snow" / "stats.json"
    return len(json.loads(path.read_text())["stages"]) if path.is_file() else 0


def _start_study(study: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "coupler.cli", "study", "run", str(study), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # one killpg stops the study, its workers and members
    )


def _kill_when(proc: subprocess.Popen, done, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        assert proc.poll() is None, proc.stderr.read().decode()[-3000:]
        assert time.monotonic() < deadline, "the study made no progress"
        time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def test_two_member_study_killed_and_run_again_finishes_only_the_missing_member(tmp_path):
    study = make_study(tmp_path / "flat", "flat", TINY_FLAT, "seeds (1 2);")
    members = prepare_members(study)
    assert [m.name for m in members] == ["seed1", "seed2"]
    # One worker runs the members one after the other: kill once the first is complete.
    proc = _start_study(study, "--workers", "1")
    _kill_when(proc, lambda: _stats_stages(members[0].path) == 1, timeout=900)
    assert _stats_stages(members[1].path) == 0

    first_log = (members[0].path / "log.snowdrift").read_text()
    report = run_study(study, workers=2, show_progress=False)
    assert report.skipped == ["seed1"] and report.done == ["seed2"] and not report.failed
    assert (members[0].path / "log.snowdrift").read_text() == first_log  # not run again
    assert "\r" not in (members[1].path / "log.snowdrift").read_text()  # no progress bars
    again = run_study(study, show_progress=False)
    assert again.skipped == ["seed1", "seed2"] and not again.done
    status = json.loads((study / "members" / "status.json").read_text())
    assert status["seed2"]["status"] == "complete" and status["seed2"]["seconds"] > 0

    summary = write_results(study)
    maps = pv.read(study / "results" / "base.vti")
    d1, d2 = (np.asarray(member_depth(m).point_data["depth"], dtype=float) for m in members)
    # float32 on disk: the maps agree with the hand-made ones to float32 rounding.
    np.testing.assert_allclose(maps.point_data["weighted"], (d1 + d2) / 2, rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(
        maps.point_data["envelope"], np.maximum(d1, d2).astype(np.float32)
    )
    # Mass: the weighted map holds the seeds' mean snow volume (the shares sum to 1).
    cell = float(maps.spacing[0] * maps.spacing[1])
    volume = summary["variants"]["base"]["weighted_volume_m3"]
    assert volume == pytest.approx((d1.sum() + d2.sum()) / 2 * cell, rel=1e-6)
    # Bare ground without wind: the depth inside the source rectangle (away from its edges) is
    # the snowfall depth, 0.05 m; 0.06 m packages on a 0.05 m layer are lumpy, and the level
    # set adds up to a voxel's rounding, so 15 % (measured +8 %).
    x, y = maps.points[:, 0], maps.points[:, 1]
    inside = (np.abs(x) < 0.9) & (np.abs(y) < 0.9)
    assert np.median(maps.point_data["weighted"][inside]) == pytest.approx(0.05, rel=0.15)
    for png in ("base_weighted.png", "base_std.png", "base_envelope.png"):
        assert (study / "results" / png).stat().st_size > 10_000


def test_a_failed_member_is_reported_with_its_log_and_the_others_finish(tmp_path):
    study = make_study(
        tmp_path / "flat",
        "flat",
        TINY_FLAT,
        "variants { base {} sunk { snowfall { source { origin (-1 -1 -3); } } } }",
    )
    report = run_study(study, workers=2, show_progress=False)
    assert report.done == ["base"] and list(report.failed) == ["sunk"]
    message = report.failed["sunk"]
    assert "log.snowdrift" in message and "below the bottom of the scene" in message
    status = json.loads((study / "members" / "status.json").read_text())
    assert status["sunk"]["status"] == "failed" and status["base"]["status"] == "complete"
    with pytest.raises(StudyError, match="sunk not complete"):
        write_results(study)


@pytest.mark.slow
@pytest.mark.cfd
def test_cube_study_of_four_directions_and_two_seeds_on_two_workers(tmp_path):
    study = make_study(
        tmp_path / "cube",
        "cube",
        CUBE_TINY,
        "windRose ((270 3 40) (0 3 20) (90 3 20) (180 3 20)); seeds (1 2);",
    )
    members = prepare_members(study)
    assert len(members) == 8
    proc = _start_study(study, "--workers", "2")
    _kill_when(proc, lambda: sum(_stats_stages(m.path) for m in members) >= 3, timeout=3000)
    complete = sorted(m.name for m in members if _stats_stages(m.path) == 1)
    assert 3 <= len(complete) < 8

    report = run_study(study, workers=2, show_progress=False)
    assert sorted(report.skipped) == complete and not report.failed
    assert sorted(report.done + report.skipped) == sorted(m.name for m in members)
    summary = write_results(study)
    maps = pv.read(study / "results" / "base.vti")
    depths = {m.name: np.asarray(member_depth(m).point_data["depth"], dtype=float) for m in members}
    by_hand = sum(m.share * 0.5 * depths[m.name] for m in members)
    np.testing.assert_allclose(maps.point_data["weighted"], by_hand, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(
        maps.point_data["envelope"], np.max(list(depths.values()), axis=0).astype(np.float32)
    )
    # Each member's wind blew its own way, through a CFD box turned to it.
    for member in members:
        stats = json.loads((member.path / "snow" / "stats.json").read_text())
        assert np.allclose(stats["stages"][0]["windDirection"], member.sector.direction)
        assert stats["stages"][0]["remeshed"] is True
    assert (study / "results" / "windrose.png").stat().st_size > 10_000
    assert [r["roof"] for r in summary["roofs"]] == ["cube"]
    assert math.isfinite(summary["roofs"][0]["envelope_max_m"])


def test_rasters_that_differ_are_resampled_onto_their_union():
    from coupler.study.combine import on_raster, shared_raster
    from coupler.study.project import depth_image

    # A plane z = 0.1 + 0.02 x + 0.01 y on a coarse and a fine raster: VTK's probe is
    # trilinear, so it reproduces a plane exactly (to float32 storage).
    def plane(origin, spacing, n):
        x = origin[0] + spacing * np.arange(n[0])
        y = origin[1] + spacing * np.arange(n[1])
        xx, yy = np.meshgrid(x, y, indexing="ij")
        return depth_image(0.1 + 0.02 * xx + 0.01 * yy, origin, spacing, 2.0)

    coarse = plane((0.0, 0.0), 0.5, (9, 5))  # x 0…4, y 0…2
    fine = plane((1.0, 0.0), 0.25, (9, 9))  # x 1…3, y 0…2
    grid = shared_raster([coarse, fine])
    assert grid.spacing[0] == 0.25 and tuple(grid.dimensions[:2]) == (17, 9)
    expected = 0.1 + 0.02 * grid.points[:, 0] + 0.01 * grid.points[:, 1]
    np.testing.assert_allclose(on_raster(coarse, grid), expected, atol=1e-6)
    inside = (grid.points[:, 0] >= 1.0 - 1e-9) & (grid.points[:, 0] <= 3.0 + 1e-9)
    sampled = on_raster(fine, grid)
    np.testing.assert_allclose(sampled[inside], expected[inside], atol=1e-6)
    assert np.all(sampled[~inside] == 0.0)  # no snow outside a member's raster


def test_study_new_writes_a_base_case_and_a_study_dictionary(tmp_path):
    from coupler.cli import main

    study = tmp_path / "s"
    assert main(["study", "new", str(study), "--scene", "cube"]) == 0
    spec = load_study(study)
    # Four sectors around the cube's wind (3 m/s from the west), two seeds.
    assert [s.bearing for s in spec.sectors] == [270.0, 0.0, 90.0, 180.0]
    assert {s.speed for s in spec.sectors} == {3.0} and spec.seeds == (1, 2)
    assert main(["study", "new", str(study), "--scene", "cube"]) == 2  # exists: --force
    assert main(["study", "report", str(study)]) == 2  # nothing ran yet: a clear error


@pytest.mark.slow
@pytest.mark.cfd
def test_member_cfd_runs_on_the_hostfile_ranks(tmp_path):
    study = make_study(tmp_path / "cube", "cube", CUBE_TINY, "")
    hosts = tmp_path / "hosts"
    hosts.write_text("localhost slots=2\n")
    report = run_study(study, np=2, hosts=hosts, show_progress=False)
    assert report.done == ["base"] and not report.failed, report.failed
    solver_log = study / "members" / "base" / "wind" / "stage_0000" / "log.simpleFoam"
    first = solver_log.read_text().splitlines()[0]
    assert "mpirun" in first and "-np 2" in first and "-parallel" in first
    # The same member with a host that does not exist fails in mpirun, with its log shown.
    (hosts).write_text("no-such-host.invalid slots=2\n")
    other = make_study(tmp_path / "other", "cube", CUBE_TINY, "")
    report = run_study(other, np=2, hosts=hosts, show_progress=False)
    assert list(report.failed) == ["base"]
    assert "simpleFoam" in report.failed["base"] or "mpirun" in report.failed["base"]
