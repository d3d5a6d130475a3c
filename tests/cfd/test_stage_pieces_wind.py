"""A split stage whose later piece re-solves the wind (``snowfall.maxStageChange`` with a
small ``wind.remeshTolerance``), on the tiny `cube` CFD case (a few minutes).

The piece must snow in the wind solved on its own surface, the stage must write that wind, and
a run resumed after the stage must go on exactly as the uninterrupted one: the next stage's
decision compares its surface with the one the last solve meshed, which a later piece's solve
saw after the stage's earlier pieces, not at the stage's start.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pyvista as pv

from coupler.loop import stages as stage_loop
from coupler.loop.pieces import PiecePlanner
from coupler.loop.stages import StageLoop, run_case
from coupler.wind.sample import read_wind_vti
from tests.helpers.cases import TINY_CUBE
from tests.helpers.volumes import closes

# Surface cell 0.35 m. maxStageChange 0.02: 7 mm a piece against a stage's 1 cm of fresh snow,
# so the planner cuts each stage in halves; the test keeps the planner's ratio at 1 (uniform
# snowfall), because the 8 cm packages' bumps would measure a ratio of about 6 and cut a stage
# into dozens of pieces, each with its CFD. remeshTolerance 0.02: the wind is re-solved once
# the surface moved 7 mm, which half a stage's packages pass (0.15 m measured), so the second
# piece re-solves.
SPLIT_WIND = {**TINY_CUBE, "snowfall.maxStageChange": 0.02, "wind.remeshTolerance": 0.02}


def stages_of(case) -> list[dict]:
    return json.loads((case / "snow" / "stats.json").read_text())["stages"]


def test_a_piece_that_resolves_the_wind_uses_it_and_resumes_identically(case_factory, monkeypatch):
    case = case_factory("cube", name="whole", **SPLIT_WIND)
    used: list = []  # the sampled wind each piece's core got, in order
    real_core_wind = stage_loop.core_wind

    def spy(wind, sampled):
        used.append(sampled)
        return real_core_wind(wind, sampled)

    monkeypatch.setattr(stage_loop, "core_wind", spy)
    monkeypatch.setattr(PiecePlanner, "measured", lambda self, change, fraction: None)
    loop = StageLoop(case, show_progress=False)
    assert loop.start_stage(resume=False) == 0
    first = loop.run_stage(0, None)
    winds = list(used)
    # Between the stages, what an interrupted run leaves on disk: a copy of the case.
    resumed = case.parent / "resumed"
    shutil.copytree(case, resumed, symlinks=True)
    loop.run_stage(1, None)
    monkeypatch.setattr(stage_loop, "core_wind", real_core_wind)

    # Stage 0: the first piece solved on the bare cube, a later one on the snow of the first.
    pieces = first.pieces
    assert [p.fraction for p in pieces] == [0.5, 0.5] and len(winds) == 2
    assert pieces[0].remeshed and pieces[0].windReason == "first solve"
    assert pieces[1].remeshed and pieces[1].windReason.startswith("surface moved")
    # That piece's core snowed in its own solve, not in the earlier piece's wind: another
    # mesh of another surface, so the samples differ.
    assert winds[1] is not winds[0]
    assert not np.array_equal(winds[1].velocity, winds[0].velocity)
    # The stage writes the wind its last piece used.
    written = read_wind_vti(case / "snow" / "stage_0000" / "wind.vti")
    np.testing.assert_array_equal(written.velocity, winds[-1].velocity)
    for record in stages_of(case):
        assert closes(record["volume"]) < 1e-3

    # Resumed after stage 0: stage 1 decides, solves and snows as the uninterrupted run did.
    run_case(resumed, resume=True, show_progress=False)
    a, b = stages_of(case), stages_of(resumed)
    for key in ("volume", "pieces", "windReason", "remeshed", "windStage", "cells"):
        assert a[1][key] == b[1][key], key
    for stage in range(2):  # (snow.vdb itself differs: OpenVDB writes a new UUID per file)
        for name, array in (("depth.vti", "depth"), ("wind.vti", "U")):
            np.testing.assert_array_equal(
                pv.read(case / "snow" / f"stage_{stage:04d}" / name).point_data[array],
                pv.read(resumed / "snow" / f"stage_{stage:04d}" / name).point_data[array],
            )
