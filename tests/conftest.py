"""Shared fixtures (small cases made from the built-in scenes, with a user's overrides; a small
real filesystem), the tiers' markers and the --stress-all option."""

from pathlib import Path

import pytest

from tests.helpers.cases import make_case
from tests.helpers.disk import tmpfs


@pytest.fixture
def case_factory(tmp_path: Path):
    def factory(scene: str, name: str | None = None, **overrides) -> Path:
        return make_case(tmp_path / (name or scene), scene, overrides)

    return factory


@pytest.fixture
def small_fs(tmp_path: Path):
    """A 64 MB tmpfs mounted for the test (skipped where mounting is not allowed)."""
    with tmpfs(tmp_path / "fs") as mount:
        yield mount


def pytest_addoption(parser):
    parser.addoption(
        "--stress-all",
        action="store_true",
        help="also run the heavy stress tests (10⁶ packages …), as `snowdrift bench --stress` does",
    )


# The tiers whose folder is their marker: every test in cfd/ runs OpenFOAM, every test in
# stress/ is a stress test, so `-m "not cfd"` and `-m stress` need no decorator to agree.
TIER_MARKERS = {"cfd": pytest.mark.cfd, "stress": pytest.mark.stress}


@pytest.hookimpl(tryfirst=True)  # before -m selects
def pytest_collection_modifyitems(config, items):
    for item in items:
        marker = TIER_MARKERS.get(item.path.parent.name)
        if marker is not None:
            item.add_marker(marker)
    if config.getoption("--stress-all"):
        return
    skip = pytest.mark.skip(reason="heavy stress case: run with --stress-all")
    for item in items:
        if "stress_all" in item.keywords:
            item.add_marker(skip)
