"""snowProperties: defaults, round trip, and a clear error for each kind of bad input."""

from pathlib import Path

import pytest
from foamlib import FoamFile

from coupler.config import (
    Snowfall,
    SnowProperties,
    SnowPropertiesError,
    load_properties,
    parse_properties,
    write_properties,
)

MINIMAL = {"objects": {"ground": {"surface": "ground.stl"}}}


def with_entry(path: str, value):
    data = {"objects": {"ground": {"surface": "ground.stl"}}}
    *parents, last = path.split(".")
    node = data
    for key in parents:
        node = node.setdefault(key, {})
    node[last] = value
    return data


def test_defaults_follow_design():
    props = parse_properties(MINIMAL)
    assert props.temperature == -3.0
    assert props.gravity == (0.0, 0.0, -9.81)
    assert props.air_density == 1.29
    assert props.wind.solver == "simpleFoam"
    assert props.wind.surface_level == (2, 3)
    assert props.wind.turbulence_model == "kEpsilon"
    assert props.snowfall.erosion.deposition == "threshold"
    assert props.snowfall.stages == 5
    assert props.packages.slide_split == 4
    assert props.level_set.half_width == 3
    assert props.objects["ground"].smoothness == 0.8
    assert props.snowfall.source.area == pytest.approx(800.0)
    assert props.snowfall.volume == pytest.approx(0.3 * 800.0)


def test_accepts_what_openfoam_users_write(tmp_path: Path):
    (tmp_path / "constant").mkdir()
    (tmp_path / "constant" / "snowProperties").write_text(
        """FoamFile { version 2.0; format ascii; class dictionary; object snowProperties; }
temperature -2;          // integer where a real is meant
wind { speed 3; direction (0 1 0); turbulentDispersion on; solver none; }
objects { a { surface "a.stl"; } b { surface b.stl; smoothness 1; } }
"""
    )
    props = load_properties(tmp_path)
    assert props.temperature == -2.0
    assert props.wind.direction == (0.0, 1.0, 0.0)
    assert props.wind.turbulent_dispersion is True
    assert not props.wind.enabled
    assert props.objects["a"].surface == "a.stl"
    assert props.objects["b"].surface == "b.stl"


def test_write_then_load_round_trips(tmp_path: Path):
    props = parse_properties(
        with_entry("snowfall.windSchedule", [{"speed": 2, "direction": [1, 1, 0]}] * 5)
    )
    write_properties(tmp_path, props)
    assert FoamFile(tmp_path / "constant" / "snowProperties")["FoamFile"]["object"] == (
        "snowProperties"
    )
    again = load_properties(tmp_path)
    assert again == props
    assert again.wind_for_stage(3).direction == (1.0, 1.0, 0.0)
    assert again.wind_for_stage(3).speed == 2.0


@pytest.mark.parametrize(
    ("data", "names"),
    [
        (with_entry("wnd", 1), ["wnd", "unknown key"]),
        (with_entry("wind.speedd", 1), ["wind.speedd", "unknown key"]),
        (with_entry("wind.speed", "fast"), ["wind.speed", "expected a number"]),
        (with_entry("wind.speed", -1), ["wind.speed", "out of range"]),
        (with_entry("wind.solver", "icoFoam"), ["wind.solver", "simpleFoam"]),
        (with_entry("wind.direction", [0, 0, 0]), ["wind.direction", "zero"]),
        (with_entry("wind.direction", [1, 0]), ["wind.direction", "vector"]),
        (with_entry("wind.surfaceLevel", [3, 2]), ["wind.surfaceLevel", "min level"]),
        (with_entry("wind.iterations", 2.5), ["wind.iterations", "integer"]),
        (with_entry("wind.turbulentDispersion", 1), ["wind.turbulentDispersion", "switch"]),
        (with_entry("temperature", 5), ["temperature", "out of range"]),
        (with_entry("temperature", float("nan")), ["temperature", "finite"]),
        (with_entry("levelSet.voxelSize", 0), ["levelSet.voxelSize", "out of range"]),
        (with_entry("levelSet.halfWidth", 1), ["levelSet.halfWidth", "≥ 2"]),
        (with_entry("packages.slideAcceleration", 2), ["packages.slideAcceleration", "≤ 1"]),
        (with_entry("packages.minSlideRadius", 0.5), ["packages.minSlideRadius", "radius"]),
        (with_entry("snowfall.source.u", [0, 0, 0]), ["snowfall.source.u", "zero"]),
        (with_entry("snowfall.source", {"u": [1, 0, 0], "v": [2, 0, 0]}), ["parallel"]),
        (with_entry("snowfall.stages", 0), ["snowfall.stages", "≥ 1"]),
        (
            with_entry("snowfall.windSchedule", [{"speed": 1, "direction": [1, 0, 0]}]),
            ["snowfall.windSchedule", "1 entries for 5 stages"],
        ),
        (with_entry("snowfall.erosion.enabled", "maybe"), ["snowfall.erosion.enabled", "switch"]),
        (
            with_entry("snowfall.erosion.deposition", "sticky"),
            ["snowfall.erosion.deposition", "tominaga"],
        ),
        (with_entry("wind.turbulenceModel", "kOmega"), ["wind.turbulenceModel", "realizableKE"]),
        (with_entry("wind", 3), ["wind", "dictionary"]),
        ({"objects": {}}, ["objects", "non-empty"]),
        ({}, ["objects", "missing"]),
        ({"objects": {"g": {"smoothness": 0.5}}}, ["objects.g", "missing surface"]),
        ({"objects": {"g": {"surface": "g.stl", "smoothness": 1.5}}}, ["objects.g.smoothness"]),
    ],
)
def test_bad_input_names_the_key(data, names):
    with pytest.raises(SnowPropertiesError) as error:
        parse_properties(data)
    message = str(error.value)
    for name in names:
        assert name in message
    assert "snowProperties" in message


def test_missing_file_says_how_to_make_one(tmp_path: Path):
    with pytest.raises(SnowPropertiesError, match="snowdrift new"):
        load_properties(tmp_path)


def test_malformed_dictionary_is_rejected(tmp_path: Path):
    (tmp_path / "constant").mkdir()
    (tmp_path / "constant" / "snowProperties").write_text("wind { speed 3; \n objects {")
    with pytest.raises(SnowPropertiesError, match="not a valid OpenFOAM dictionary"):
        load_properties(tmp_path)


def test_default_object_is_a_dataclass_instance():
    assert isinstance(parse_properties(MINIMAL), SnowProperties)


def wind_props(**wind):
    return parse_properties({"wind": wind, "objects": {"ground": {"surface": "ground.stl"}}})


def test_near_cell_size_must_halve_the_background_cell():
    assert wind_props().wind.near_level == 0  # default: no near box, as before
    props = wind_props(cellSize=0.5, nearCellSize=0.0625)
    assert props.wind.near_level == 3 and props.wind.finest_cell_size == 0.0625
    for bad in (0.1, 0.5, 1.0):
        with pytest.raises(SnowPropertiesError) as error:
            wind_props(cellSize=0.5, nearCellSize=bad)
        assert "wind.nearCellSize" in str(error.value) and "0.25, 0.125" in str(error.value)


def test_docs_key_table_is_generated_from_the_key_definitions():
    # docs/keys.md is `snowdrift keys --markdown`: regenerate it after changing a key.
    from coupler.config.table import markdown, rows

    committed = (Path(__file__).parents[2] / "docs" / "keys.md").read_text()
    assert committed == markdown(), (
        "docs/keys.md is stale: snowdrift keys --markdown > docs/keys.md"
    )
    paths = [row[0] for row in rows()]
    assert "wind.remeshTolerance" in paths and "objects.NAME.surface" in paths
    assert len(paths) == len(set(paths))


def test_stage_target_splits_the_final_error_over_the_stages():
    # Independent stages add in quadrature: S stages at e each leave e / sqrt(S) on the depth.
    from coupler.loop.core import stage_target

    assert stage_target(Snowfall(target_error=0.05, stages=3)) == pytest.approx(0.05 * 3**0.5)
    assert stage_target(Snowfall(target_error=0.05, stages=1)) == 0.05
    assert stage_target(Snowfall(target_error=0.4, stages=4)) == 0.5  # the key's own bound
    assert stage_target(Snowfall(target_error=0.0, stages=3)) == 0.0
