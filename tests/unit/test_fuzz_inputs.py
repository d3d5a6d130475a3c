"""Fuzz the snowProperties reader and the surface loader: bad input must give our own clear
error (SnowPropertiesError / SurfaceError), never another exception or a crash."""

from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coupler.case.surfaces import SurfaceError, load_closed_surface
from coupler.config import SnowPropertiesError, load_properties, parse_properties

FUZZ = settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)

scalars = st.one_of(
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=8),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.text(max_size=6), inner, max_size=4),
    ),
    max_leaves=12,
)
KEYS = ["temperature", "wind", "snowfall", "packages", "levelSet", "objects", "seed", "gravity"]


@FUZZ
@given(st.dictionaries(st.sampled_from(KEYS), values, max_size=6))
def test_parse_properties_only_raises_its_own_error(data):
    try:
        props = parse_properties(data)
    except SnowPropertiesError as error:
        assert "snowProperties" in str(error)
    else:
        assert props.objects  # a success means a usable configuration


@FUZZ
@given(st.text(max_size=300))
def test_reader_survives_arbitrary_text(tmp_path: Path, text: str):
    (tmp_path / "constant").mkdir(exist_ok=True)
    (tmp_path / "constant" / "snowProperties").write_text(text)
    try:
        load_properties(tmp_path)
    except SnowPropertiesError:
        pass


@FUZZ
@given(st.binary(max_size=400))
def test_surface_loader_survives_arbitrary_bytes(tmp_path: Path, blob: bytes):
    path = tmp_path / "fuzz.stl"
    path.write_bytes(blob)
    try:
        points, triangles = load_closed_surface(path)
    except SurfaceError as error:
        assert "fuzz.stl" in str(error)
    else:
        assert np.isfinite(points).all() and len(triangles) > 0
