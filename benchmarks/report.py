"""Markdown tables of the run-time-against-error results (the figures quoted in the READMEs).

Reads benchmarks/results/{levelset,update_every,cfd_knobs,skip,memory}[_quick].json and
writes benchmarks/results/summary[_quick].md (and prints it).

    python3 -m benchmarks.report [--quick]
"""

from __future__ import annotations

import argparse
import json

from benchmarks.harness import RESULTS, ROOT
from benchmarks.harness.metrics import pareto_front


def md(rows: list[dict], columns: list[tuple[str, str, str]]) -> str:
    out = ["| " + " | ".join(h for h, _, _ in columns) + " |"]
    out.append("|" + "|".join("---:" for _ in columns) + "|")
    for r in rows:
        cells = []
        for _, k, f in columns:
            v = r.get(k)
            cells.append("" if v is None else (format(v, f) if f else str(v)))
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def mark_front(rows: list[dict]) -> list[dict]:
    """Copy of the rows with ``front`` = "★" on the Pareto front (error > 0 only)."""
    measured = [i for i, r in enumerate(rows) if r.get("error")]
    front = {
        measured[i]
        for i in pareto_front(
            [rows[i]["seconds"] for i in measured], [rows[i]["error"] for i in measured]
        )
    }
    return [
        {**r, "front": "★" if i in front else ("ref" if not r.get("error") else "")}
        for i, r in enumerate(rows)
    ]


SWEEP = [
    ("setting", "setting", ""),
    ("s", "seconds", ".1f"),
    ("error", "error", ".4f"),
    ("front", "front", ""),
    ("voxels", "voxels", ",d"),
    ("packages", "packages", ",d"),
    ("vol. err", "volumeError", ".2%"),
    ("discarded", "discardedShare", ".2%"),
    ("slope°", "maxSlopeDeg", ".1f"),
    ("bound°", "slopeBoundDeg", ".1f"),
    ("peak MiB", "peakRssMiB", ".0f"),
]


def load(name: str, quick: bool) -> dict | None:
    path = RESULTS / f"{name}{'_quick' if quick else ''}.json"
    return json.loads(path.read_text()) if path.is_file() else None


def section_levelset(d: dict) -> list[str]:
    out = []
    for scene in ("flat", "sphere"):
        for knob, data in d[scene].items():
            fixed = ", ".join(f"`{k}` {v:g}" for k, v in data["fixed"].items())
            cols = list(SWEEP)
            if scene == "flat":
                cols[2] = ("RMS [m]", "error", ".4f")
                cols.insert(3, ("bias [m]", "flat_bias", "+.4f"))
                cols.insert(4, ("RMS 0.2 m cells", "flat_rmsCell", ".4f"))
            else:
                cols[2] = ("L1 vs finest", "error", ".3f")
            note = ""
            if "seedNoise" in data:
                note = (
                    f" Seed-to-seed noise at the finest setting: {data['seedNoise']['error']:.3f}."
                )
            out.append(f"**{scene}, `{knob}`** ({fixed}).{note}\n")
            out.append(md(mark_front(data["rows"]), cols) + "\n")
    return out


def section_update_every(d: dict) -> list[str]:
    cols = list(SWEEP) + [("updates", "updates", ",d")]
    cols[2] = ("L1 vs finest", "error", ".3f")
    out = [
        f"**sphere, `packages.updateEvery`**. Seed-to-seed noise: "
        f"{d['sphere']['seedNoise']['error']:.3f}.\n",
        md(mark_front(d["sphere"]["rows"]), cols) + "\n",
    ]
    cols = list(SWEEP) + [("updates", "updates", ",d")]
    cols[2] = ("RMS [m]", "error", ".4f")
    out += [
        f"**flat, `packages.updateEvery`** (analytic depth {d['flat']['analyticDepth']} m).\n",
        md(mark_front(d["flat"]["rows"]), cols) + "\n",
    ]
    return out


def section_cfd(d: dict) -> list[str]:
    cols = [
        ("setting", "setting", ""),
        ("s", "seconds", ".1f"),
        ("L1 vs finest", "error", ".3f"),
        ("front", "front", ""),
        ("cells", "cells", ",d"),
        ("mesh s", "meshSeconds", ".1f"),
        ("cfd s", "cfdSeconds", ".1f"),
        ("sample s", "sampleSeconds", ".1f"),
        ("core s", "coreSeconds", ".1f"),
        ("discarded", "discardedShare", ".1%"),
        ("slope°", "maxSlopeDeg", ".1f"),
        ("bound°", "slopeBoundDeg", ".1f"),
        ("OpenFOAM MiB", "childPeakRssMiB", ".0f"),
    ]
    out = [
        f"Seed-to-seed noise at the finest cell size: {d['seedNoise']['error']:.3f} "
        f"(on {d['compareCell']:g} m cells).\n"
    ]
    for knob, data in d["sweeps"].items():
        fixed = ", ".join(f"`{k}` {v:g}" for k, v in data["fixed"].items())
        out.append(f"**houses, `wind.{knob}`** ({fixed}).\n")
        out.append(md(mark_front(data["rows"]), cols) + "\n")
    return out


def section_skip(d: dict) -> list[str]:
    noise = d["remesh"].get("seedNoise")
    note = f" Seed-to-seed noise: {noise['error']:.3f}." if noise else ""
    out = [
        "**Remesh tolerance** (houses; reference: `remeshTolerance 0`, re-solve every stage)."
        + note
        + "\n"
    ]
    out.append(
        md(
            d["remesh"]["rows"],
            [
                ("`remeshTolerance`", "setting", ""),
                ("s", "seconds", ".1f"),
                ("wind phases s", "cfdSeconds", ".1f"),
                ("solves", "solves", "d"),
                ("stages", "stages", "d"),
                ("speed-up", "speedup", ".2f"),
                ("wind-phase speed-up", "cfdSpeedup", ".2f"),
                (f"L1 ({d['remesh']['compareCell']:g} m cells)", "error", ".3f"),
            ],
        )
        + "\n"
    )
    n = d["noCfd"]["seedNoise"]["error"]
    out.append(
        f"**No CFD without wind** (sphere; reference: simpleFoam at 0.01 m/s). "
        f"Seed-to-seed noise: {n:.3f}.\n"
    )
    out.append(
        md(
            d["noCfd"]["rows"],
            [
                ("run", "setting", ""),
                ("s", "seconds", ".1f"),
                ("wind phases s", "cfdSeconds", ".1f"),
                ("cells", "cells", ",d"),
                ("speed-up", "speedup", ".2f"),
                (f"L1 ({d['noCfd']['compareCell']:g} m cells)", "error", ".3f"),
            ],
        )
        + "\n"
    )
    rows = [
        {
            **r,
            "snowP95": r["eikonalSnow"]["p95"],
            "snowMedian": r["eikonalSnow"]["median"],
            "freshP95": r["eikonalFreshSolid"]["p95"],
        }
        for r in d["renormalise"]["rows"]
    ]
    out.append("**Renormalise only what changed** (sphere; per level-set update).\n")
    out.append(
        md(
            rows,
            [
                ("voxel", "voxelSize", "g"),
                ("voxels", "voxels", ",d"),
                ("updates", "updates", ",d"),
                ("local ms", "localRenormMs", ".2f"),
                ("voxels renormalised", "localVoxelsPerUpdate", ",d"),
                ("tracker whole grid ms", "trackerFullMs", ".1f"),
                ("tracker masked ms", "trackerMaskedMs", ".1f"),
                ("× vs whole", "speedupVsFull", ".0f"),
                ("stage × (est.)", "stageSpeedup", ".2f"),
                ("‖∇φ‖−1 median", "snowMedian", ".3f"),
                ("p95", "snowP95", ".3f"),
                ("fresh solid p95", "freshP95", ".3f"),
                ("NormGrad fails", "normGradFailureShare", ".2%"),
            ],
        )
        + "\n"
    )
    return out


def section_memory(d: dict) -> list[str]:
    f, v = d["fit"], d["verdict"]
    per_package = (
        f"{f['bytesPerPackage']:.0f} B per package"
        if f["bytesPerPackage"]
        else "no measurable growth with the package count"
    )
    out = [
        md(
            d["rows"],
            [
                ("sweep", "sweep", ""),
                ("effective", "effective", ""),
                ("voxels", "voxels", ",d"),
                ("packages", "packages", ",d"),
                ("s", "seconds", ".1f"),
                ("vol. err", "volumeError", ".2%"),
                ("peak RSS MiB", "peakRssMiB", ".0f"),
            ],
        )
        + "\n",
        f"Imports alone: {d['baselineMiB']:.0f} MiB. Fit: {f['baseMiB']:.0f} MiB + "
        f"{f['bytesPerVoxel']:.0f} B per voxel; {per_package}. Sphere at 512³ effective: "
        f"{v['sphere512Voxels']:,} voxels, peak {v['sphere512PeakMiB']:.0f} MiB "
        f"({'measured' if v['sphere512Measured'] else 'extrapolated'}); 24 GiB holds "
        f"~{v['voxelsFitting24GiB']:.2g} voxels; a band filling the whole 512³ box "
        f"({v['dense512Voxels']:,} voxels) would need ~{v['dense512PeakGiB']:.1f} GiB. "
        f"Fits 24 GiB: {'yes' if v['fits24GiB'] else 'NO'}.\n",
    ]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    parts = []
    for name, title, fn in (
        ("levelset", "Level-set voxel size and package radius", section_levelset),
        ("update_every", "updateEvery", section_update_every),
        ("cfd_knobs", "CFD knobs (houses)", section_cfd),
        ("skip", "Skip logic", section_skip),
        ("memory", "Memory", section_memory),
    ):
        d = load(name, args.quick)
        if d is None:
            continue
        m = d["machine"]
        parts.append(f"### {title}\n\n_{m['time']}, {m['cpus']} CPUs, load {m['loadAverage']}_\n")
        parts += fn(d)
    text = "\n".join(parts)
    out = RESULTS / f"summary{'_quick' if args.quick else ''}.md"
    out.write_text(text)
    print(text)
    print(f"wrote {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
