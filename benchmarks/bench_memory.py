"""Peak memory (RSS) against voxel count and package count, and the 512^3-effective question.

Every point is a whole run in its own Python process (stage loop, core, outputs); its peak
resident set (VmHWM) is read at the end of the process. "Effective resolution" is the
scene's largest horizontal extent over the voxel size (the thesis's 128^3 for the sphere is
2 m / 128); the level set is a narrow band, so its voxel count grows with surface area,
not with the box volume.

- voxels: ``sphere`` (5 m ground), no wind, a little snow, voxel = 5 m / N for N = 64 ...
  512 (quick stops at 256);
- packages: ``houses`` with ``wind.solver none`` (960 m^2 source), 0.1 m voxels, N packages
  of 0.1 m per stage for N = 10^3 ... 10^5 (quick stops at 10^4);
- a fit RSS = base + a * voxels + b * packages over every run, the extrapolated RSS of a
  512^3-effective sphere scene (measured directly in the full run), and the voxel count at
  which 24 GiB would run out.

Writes benchmarks/results/memory.json and memory.png (``_quick`` with --quick).

    python3 -m benchmarks.bench_memory [--quick]
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from benchmarks.harness import RESULTS, ROOT
from benchmarks.harness.cases import work_dir
from benchmarks.harness.results import table, write_results
from benchmarks.harness.runner import run_point

GIB = 1024.0  # MiB
BUDGET_GIB = 24.0
SPHERE_EXTENT = 5.0  # [m] the sphere scene's ground
HOUSES_SOURCE_AREA = 40.0 * 24.0  # [m^2]


def baseline_mib() -> float:
    """Peak RSS of a process that only imports what a run imports."""
    code = (
        "import coupler.loop.stages, snow_core, pyvista;"
        "from benchmarks.harness.runner import peak_rss_mib; print(peak_rss_mib())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    return float(out.stdout.split()[-1])


def voxel_runs(efficiencies: list[int], work: Path) -> list[dict]:
    rows = []
    for eff in efficiencies:
        voxel = SPHERE_EXTENT / eff
        radius = max(0.05, voxel)
        overrides = {
            "snowfall.stages": 1,
            "snowfall.depth": 0.05,
            "levelSet.voxelSize": round(voxel, 6),
            "packages.radius": round(radius, 6),
            "packages.minSlideRadius": round(max(0.03, voxel), 6),
        }
        r = run_point("sphere", overrides, work, name=f"eff{eff}")
        rows.append({"sweep": "voxels", "effective": eff, "voxelSize": voxel, **r.summary()})
        print(
            f"  sphere {eff}^3 effective (voxel {voxel:.4f}): {r.voxels} voxels,"
            f" {r.packages} packages, peak {r.peak_rss_mib:.0f} MiB, {r.seconds:.1f} s",
            flush=True,
        )
    return rows


def package_runs(counts: list[int], work: Path) -> list[dict]:
    rows = []
    radius = 0.1
    v_pkg = 4.0 / 3.0 * math.pi * radius**3
    for n in counts:
        overrides = {
            "wind.solver": "none",
            "snowfall.stages": 1,
            "snowfall.depth": round(n * v_pkg / HOUSES_SOURCE_AREA, 9),
            "levelSet.voxelSize": 0.1,
            "packages.radius": radius,
            "packages.minSlideRadius": 0.1,
        }
        r = run_point("houses", overrides, work, name=f"n{n}")
        rows.append({"sweep": "packages", "requestedPackages": n, **r.summary()})
        print(
            f"  houses, no wind, {r.packages} packages: {r.voxels} voxels,"
            f" peak {r.peak_rss_mib:.0f} MiB, {r.seconds:.1f} s",
            flush=True,
        )
    return rows


def fit(vrows: list[dict], prows: list[dict]) -> dict:
    """RSS = base + a * voxels from the voxel sweep; b [bytes/package] from the package sweep
    as the slope of RSS - a * voxels against packages (None when it is below what the
    measurement resolves, i.e. not positive)."""
    a = np.array([[1.0, r["voxels"]] for r in vrows])
    y = np.array([r["peakRssMiB"] for r in vrows])
    (base, per_voxel), *_ = np.linalg.lstsq(a, y, rcond=None)
    resid = y - a @ np.array([base, per_voxel])
    per_package = None
    if len(prows) >= 2:
        x = np.array([r["packages"] for r in prows], dtype=float)
        z = np.array([r["peakRssMiB"] - per_voxel * r["voxels"] for r in prows])
        slope = float(np.polyfit(x, z, 1)[0]) * 2**20
        per_package = slope if slope > 0 else None
    return {
        "baseMiB": float(base),
        "bytesPerVoxel": float(per_voxel * 2**20),
        "bytesPerPackage": per_package,
        "maxResidualMiB": float(np.abs(resid).max()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="up to 256^3 and 10^4 packages")
    args = parser.parse_args()
    effs = [64, 128, 256] if args.quick else [64, 128, 256, 384, 512]
    counts = [1000, 10000] if args.quick else [1000, 10000, 100000]
    work = work_dir("memory")
    try:
        base = baseline_mib()
        print(f"  imports only: {base:.0f} MiB", flush=True)
        vrows = voxel_runs(effs, work)
        prows = package_runs(counts, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    model = fit(vrows, prows)
    # Voxels grow as effective^p (narrow band: p ~ 2); extrapolate the sphere to 512^3.
    e = np.log([r["effective"] for r in vrows])
    v = np.log([r["voxels"] for r in vrows])
    p, c = np.polyfit(e, v, 1)
    measured_512 = next((r for r in vrows if r["effective"] == 512), None)
    voxels_512 = measured_512["voxels"] if measured_512 else float(math.exp(c) * 512**p)
    rss_512 = (
        measured_512["peakRssMiB"]
        if measured_512
        else model["baseMiB"] + model["bytesPerVoxel"] * voxels_512 / 2**20
    )
    per_voxel = max(model["bytesPerVoxel"], 1.0)
    budget_voxels = (BUDGET_GIB * GIB - model["baseMiB"]) * 2**20 / per_voxel
    dense = 512**3
    verdict = {
        "sphere512Voxels": int(voxels_512),
        "sphere512PeakMiB": float(rss_512),
        "sphere512Measured": measured_512 is not None,
        "voxelGrowthExponent": float(p),
        "voxelsFitting24GiB": float(budget_voxels),
        "dense512Voxels": dense,
        "dense512PeakGiB": float((model["baseMiB"] + model["bytesPerVoxel"] * dense / 2**20) / GIB),
        "fits24GiB": bool(rss_512 < BUDGET_GIB * GIB),
        "denseBandFits24GiB": bool(
            model["baseMiB"] + model["bytesPerVoxel"] * dense / 2**20 < BUDGET_GIB * GIB
        ),
    }
    cols = [
        ("sweep", "sweep", ""),
        ("effective", "effective", ""),
        ("voxels", "voxels", "d"),
        ("packages", "packages", "d"),
        ("seconds", "seconds", ".1f"),
        ("peak MiB", "peakRssMiB", ".0f"),
    ]
    per_package = (
        f"{model['bytesPerPackage']:.0f} B each"
        if model["bytesPerPackage"]
        else "no measurable growth"
    )
    print(f"\npeak RSS against voxels and packages (imports alone: {base:.0f} MiB)")
    print(table(vrows + prows, cols))
    print(
        f"\nfit: RSS = {model['baseMiB']:.0f} MiB + {model['bytesPerVoxel']:.0f} B/voxel;"
        f" packages: {per_package} (max residual {model['maxResidualMiB']:.0f} MiB)"
    )
    print(
        f"sphere at 512^3 effective: {verdict['sphere512Voxels']} voxels,"
        f" {'measured' if measured_512 else 'extrapolated'} peak"
        f" {verdict['sphere512PeakMiB']:.0f} MiB (voxels ~ effective^{p:.2f});"
        f" 24 GiB holds ~{budget_voxels:.3g} voxels; even a band filling the whole 512^3 box"
        f" ({dense} voxels) would need ~{verdict['dense512PeakGiB']:.1f} GiB"
    )
    write_results(
        "memory",
        {"baselineMiB": base, "rows": vrows + prows, "fit": model, "verdict": verdict},
        args.quick,
    )
    plot(vrows, prows, model, base, args.quick)


def plot(vrows: list[dict], prows: list[dict], model: dict, base: float, quick: bool) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10.4, 4.0))
    for ax, rows, key, xlabel, slope in (
        (axes[0], vrows, "voxels", "active voxels (sphere, N^3 effective)", "bytesPerVoxel"),
        (axes[1], prows, "packages", "packages in the stage (houses, no wind)", "bytesPerPackage"),
    ):
        x = np.array([r[key] for r in rows], dtype=float)
        ax.plot(x, [r["peakRssMiB"] for r in rows], "o", label="measured peak RSS")
        for r in rows:
            label = f"{r['effective']}^3" if key == "voxels" else f"{r['voxels']:.2g} voxels"
            ax.annotate(
                label,
                (r[key], r["peakRssMiB"]),
                textcoords="offset points",
                xytext=(4, 4),
                fontsize=7,
            )
        xs = np.linspace(0, x.max() * 1.1, 50)
        if key == "voxels":
            ax.plot(
                xs,
                model["baseMiB"] + model[slope] * xs / 2**20,
                "-",
                color="gray",
                lw=1,
                label=f"fit: {model[slope]:.0f} B per voxel",
            )
        elif model[slope]:
            v = np.mean([r["voxels"] for r in rows])
            ax.plot(
                xs,
                model["baseMiB"] + (model["bytesPerVoxel"] * v + model[slope] * xs) / 2**20,
                "-",
                color="gray",
                lw=1,
                label=f"fit: {model[slope]:.0f} B per package",
            )
        ax.axhline(base, color="tab:green", ls=":", lw=1, label="imports alone")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("peak RSS [MiB]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Peak memory" + (" (--quick)" if quick else ""), fontsize=10)
    fig.tight_layout()
    path = RESULTS / f"memory{'_quick' if quick else ''}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
