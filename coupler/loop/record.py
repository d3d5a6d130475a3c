"""What a run records per stage: the typed source of every name in ``snow/stats.json``.

Field names are the JSON keys (camelCase, as the core's stats and OpenFOAM dictionaries
spell them), so a name is written once. ``stats.json`` is::

    {"case": NAME, "caseFormat": N, "inputs": SHA1, "stages": [StageRecord, ...]}

Usage::

    record = StageRecord(stage=0, volume=Volumes(...), ...)
    stats = RunStats(case="mycase", inputs=sha1)
    stats.stages.append(record)
    write_json(path, stats.to_json())
    RunStats.from_json(json.loads(path.read_text())).stages[-1].windStage
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from coupler.case.checks import CASE_FORMAT


@dataclass
class Volumes:
    """Snow volumes of one stage [m³]: where the emitted (and eroded) snow went."""

    emitted: float
    eroded: float
    deposited: float
    levelSet: float  # the change of the snow level sets' volume over the stage
    inFlight: float
    sliding: float
    left: float
    discarded: float
    packed: float
    avalanched: float


@dataclass
class ErosionRecord:
    """The erosion step of one stage (``snowfall.erosion``)."""

    faces: int  # CFD wall faces
    erodingFaces: int  # faces where u* > u*t
    maxUStar: float  # [m/s]
    maxDepth: float  # [m] deepest erosion over the stage
    volume: float  # [m³] taken off the snow and entrained as packages
    packages: int
    hops: int = 0  # landings that did not settle: saltated on


@dataclass
class ErrorRecord:
    """The Monte-Carlo error of one stage's deposit (flux deposition, ``packages.batches``)."""

    relative: float  # median over snow-covered cells of standard error / depth
    cells: int  # the snow-covered cells of that median
    cell: float  # [m] their side
    batches: int  # independent package batches the error comes from
    target: float  # snowfall.targetError (0: none), the final depth's
    stageTarget: float  # what this stage was traced to: target x sqrt(stages)
    packagesNeeded: int  # what the target needed where packages.maxCount capped it (else 0)
    subSteps: int  # level-set growths of the stage


@dataclass
class PieceRecord:
    """One piece of a stage split by ``snowfall.maxStageChange`` (:mod:`coupler.loop.pieces`)."""

    fraction: float  # share of the stage's snow (and erosion time)
    surfaceChange: float  # [m] largest change of the column depth over the piece
    emitted: float  # [m³]
    remeshed: bool  # the CFD meshed and solved the piece's surface
    windReason: str


@dataclass
class StageRecord:
    """One complete stage, as listed in ``stats.json``."""

    stage: int
    volume: Volumes
    maxSlopeDeg: float
    thetaAORDeg: float
    packages: int
    collisions: int
    updates: int
    remeshed: bool  # the CFD meshed and solved this stage's surface
    windReason: str  # why the wind was solved, reused or absent
    windSpeed: float
    windDirection: list[float]
    windStage: int  # the stage whose solve produced the wind used
    snowSha1: str  # of snow.vdb, checked on resume
    cells: int  # of the CFD mesh the wind came from (0 without wind)
    voxels: int
    seconds: dict[str, float]
    erosion: ErosionRecord | None = None
    error: ErrorRecord | None = None
    pieces: list[PieceRecord] = field(default_factory=list)  # with snowfall.maxStageChange > 0

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        for optional in ("erosion", "error"):
            if out[optional] is None:
                del out[optional]
        if not self.pieces:
            del out["pieces"]
        return out

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> StageRecord:
        values = {f.name: data[f.name] for f in fields(cls) if f.name in data}
        values["volume"] = Volumes(**data["volume"])
        if "erosion" in data:
            values["erosion"] = ErosionRecord(**data["erosion"])
        if "error" in data:
            values["error"] = ErrorRecord(**data["error"])
        values["pieces"] = [PieceRecord(**piece) for piece in data.get("pieces", [])]
        return cls(**values)


@dataclass
class RunStats:
    """``stats.json``: the case, the fingerprint of its inputs and the complete stages."""

    case: str
    inputs: str
    stages: list[StageRecord] = field(default_factory=list)
    caseFormat: int = CASE_FORMAT  # version of what a run writes under CASE/snow/

    def to_json(self) -> dict[str, Any]:
        return {
            "case": self.case,
            "caseFormat": self.caseFormat,
            "inputs": self.inputs,
            "stages": [s.to_json() for s in self.stages],
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RunStats:
        return cls(
            data.get("case", ""),
            data.get("inputs", ""),
            [StageRecord.from_json(s) for s in data["stages"]],
            int(data.get("caseFormat", 1)),
        )
