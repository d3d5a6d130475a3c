"""Adaptive stage length (``snowfall.maxStageChange``) on a tiny windless case (seconds).

The `overhang` scene in still air, 2 stages of 1.7 cm of fresh snow each. The CFD surface cell
is set to 1 m (``wind.cellSize`` 2, ``surfaceLevel`` (1 1); no CFD runs), so with
``maxStageChange`` 0.01 a stage may move the surface by 1 cm: each stage falls in at least
two pieces.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import pyvista as pv

from coupler.config import load_properties
from coupler.loop import stages as stage_loop
from coupler.loop.pieces import PiecePlanner, surface_change
from coupler.loop.stages import run_case
from tests.helpers.cases import make_case
from tests.helpers.volumes import closes

STILL_AIR = {
    "snowfall.stages": 2,
    "snowfall.depth": 0.034,
    "levelSet.voxelSize": 0.03,
    "packages.radius": 0.06,
    "packages.minSlideRadius": 0.04,
    "wind.solver": "none",
    "wind.cellSize": 2.0,
    "wind.surfaceLevel": [1, 1],
}
SPLIT = {**STILL_AIR, "snowfall.maxStageChange": 0.01}


def stages_of(case) -> list[dict]:
    return json.loads((case / "snow" / "stats.json").read_text())["stages"]


def depth(case, stage: int) -> np.ndarray:
    return pv.read(case / "snow" / f"stage_{stage:04d}" / "depth.vti").point_data["depth"]


def test_planner_cuts_the_rest_into_equal_pieces_under_the_limit():
    planner = PiecePlanner(limit=0.01, stage_depth=0.025)
    assert planner.pieces_left(1.0) == 3  # 2.5 cm in pieces of at most 1 cm
    assert planner.next_fraction(1.0) == pytest.approx(1 / 3)
    planner.measured(change=0.02, fraction=0.2)  # a drift: 4 × the fresh 5 mm
    assert planner.ratio == pytest.approx(4.0)
    assert planner.pieces_left(0.8) == 8  # 4 × 2 cm left in pieces of 1 cm
    planner.measured(change=0.0, fraction=0.1)  # never below uniform snowfall
    assert planner.ratio == 1.0
    assert PiecePlanner(limit=0.0, stage_depth=1.0).pieces_left(1.0) == 1  # off


def test_surface_change_is_averaged_over_a_cfd_cell():
    before = np.zeros((4, 6))
    after = before.copy()
    after[0, 0] = 0.4  # one package's bump in a 2 × 2 tile: 0.1 on average
    after[2:, 4:] = 0.05  # a whole tile 5 cm deeper
    assert surface_change(before, after, 2) == pytest.approx(0.1)
    assert surface_change(before, after, 1) == pytest.approx(0.4)


@pytest.fixture(scope="module")
def split_case(tmp_path_factory):
    """An uninterrupted run with split stages."""
    case = make_case(tmp_path_factory.mktemp("pieces") / "split", "overhang", SPLIT)
    run_case(case, show_progress=False)
    return case


def test_split_stages_keep_the_stage_volume_and_folders(split_case):
    case = split_case
    props = load_properties(case)
    stage_volume = props.snowfall.volume / props.snowfall.stages
    records = stages_of(case)
    assert [r["stage"] for r in records] == [0, 1]
    assert sorted(p.name for p in (case / "snow").glob("stage_*")) == ["stage_0000", "stage_0001"]
    for record in records:
        pieces = record["pieces"]
        assert len(pieces) >= 2  # 1.7 cm fresh > the 1 cm limit
        assert math.fsum(p["fraction"] for p in pieces) == pytest.approx(1.0, abs=1e-12)
        # Each piece emits its share; the stage emits its volume (the core's packages
        # share a piece's volume exactly, so only rounding separates them).
        for p in pieces:
            assert p["emitted"] == pytest.approx(p["fraction"] * stage_volume, rel=1e-9)
        assert record["volume"]["emitted"] == pytest.approx(stage_volume, rel=1e-9)
        assert closes(record["volume"]) < 1e-6
        # What the planner chose: equal shares of the rest, as many as keep the predicted
        # change (ratio × fresh depth × share) under the limit.
        left, ratio = 1.0, None
        for p in pieces:
            if ratio is not None:
                predicted = ratio * (props.snowfall.depth / props.snowfall.stages) * left
                n = max(1, math.ceil(predicted / 0.01 - 1e-9))
                assert p["fraction"] == pytest.approx(left / n, rel=1e-9)
            left -= p["fraction"]
            fresh = p["fraction"] * props.snowfall.depth / props.snowfall.stages
            ratio = max(1.0, p["surfaceChange"] / fresh)


def test_piece_zero_is_the_unsplit_stage(case_factory):
    # A limit no stage reaches: one piece per stage, drawn from the stage's own streams, so
    # the snow is that of a run without splitting, to the bit.
    whole = case_factory("overhang", name="whole", **STILL_AIR)
    once = case_factory("overhang", name="once", **{**STILL_AIR, "snowfall.maxStageChange": 100})
    run_case(whole, show_progress=False)
    run_case(once, show_progress=False)
    a, b = stages_of(whole), stages_of(once)
    assert [len(r["pieces"]) for r in b] == [1, 1]
    assert "pieces" not in a[0]
    assert [r["volume"] for r in a] == [r["volume"] for r in b]
    for stage in range(2):
        np.testing.assert_array_equal(depth(whole, stage), depth(once, stage))


def test_resume_between_pieces_is_exact(split_case, case_factory, monkeypatch):
    whole = split_case
    broken = case_factory("overhang", name="broken", **SPLIT)

    real = stage_loop.StageLoop.run_piece
    calls = []

    def interrupted(self, stage, piece, fraction, timer, bar):
        if stage == 1 and piece == 1:  # after stage 1's first piece ran in memory
            raise KeyboardInterrupt
        calls.append((stage, piece))
        return real(self, stage, piece, fraction, timer, bar)

    monkeypatch.setattr(stage_loop.StageLoop, "run_piece", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_case(broken, show_progress=False)
    monkeypatch.setattr(stage_loop.StageLoop, "run_piece", real)
    assert (1, 0) in calls
    assert [r["stage"] for r in stages_of(broken)] == [0]
    assert not (broken / "snow" / "stage_0001").exists()

    run_case(broken, resume=True, show_progress=False)
    a, b = stages_of(whole), stages_of(broken)
    assert [r["volume"] for r in a] == [r["volume"] for r in b]
    assert [r["pieces"] for r in a] == [r["pieces"] for r in b]
    for stage in range(2):
        np.testing.assert_array_equal(depth(whole, stage), depth(broken, stage))
