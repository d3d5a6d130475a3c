"""snow_core benchmark: the `sphere` scene (radius 1 m on the ground) at the thesis's 128^3
effective resolution (voxel 2 m / 128 = 1.5625 cm), run to saturation (a stage that adds
under 5 % to the snow on the sphere above its equator), then the cost of a level-set update
at 128^3, 256^3 and 512^3 effective.

Prints a summary and writes benchmarks/results/core_sphere.json (core_sphere_quick.json with
--quick, so a quick run never replaces the full figures). Run:
    python3 -m benchmarks.bench_core_sphere [--quick]
        [--temperature T] [--avalanche-depth D] [--no-scaling] [--deposition flux]
        [--package-count N]
--temperature runs saturation at T only, --avalanche-depth sets StageParams.avalanche_depth
(0 turns the angle-of-repose relaxation off), --no-scaling skips the update-cost part,
--deposition sets StageParams.deposition (package, the default, or flux: the same packages,
their snow grown as one layer a sub-step), --package-count sets StageParams.package_count
(flux: N lighter packages a stage carry the same snowfall); any of them writes
core_sphere_<options>.json instead.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

import snow_core as sc
from benchmarks.harness import RESULTS
from tests.helpers.meshes import box, icosphere

CALM = sc.Wind(speed=0.0)


def scene_at(voxel: float, ground_half: float = 1.6) -> sc.Scene:
    scene = sc.Scene(voxel_size=voxel, half_width=3)
    g = ground_half
    scene.add_object("ground", *box((-g, -g, -0.2), (g, g, 0.0)), 0.5)
    scene.add_object("sphere", *icosphere((0, 0, 1.0), 1.0, 5), 0.5)
    return scene


AVALANCHE_DEPTH = sc.StageParams().avalanche_depth
DEPOSITION = sc.StageParams().deposition
PACKAGE_COUNT = 0


def params(volume: float, stage: int, voxel: float, temperature: float, radius: float):
    p = sc.StageParams()
    p.avalanche_depth = AVALANCHE_DEPTH
    p.deposition = DEPOSITION
    p.package_count = PACKAGE_COUNT
    p.temperature = temperature
    p.volume = volume
    p.stage = stage
    p.source_origin, p.source_u, p.source_v = (-1.2, -1.2, 2.6), (2.4, 0, 0), (0, 2.4, 0)
    p.package_radius = radius
    p.min_slide_radius = max(0.6 * radius, 0.9 * voxel)
    # The flux spreads over its largest kernel, 3 voxels (4.7 cm), the nearest to the
    # packages' own radius (5 cm): with 2 voxels, 10^5 packages a stage lay a layer lumpy
    # enough on the cap's flanks that the relaxation cut 4-18 % of the snowfall a stage
    # (2-6 % with 3), and the stages took 1.2-1.7x as long.
    p.kernel_radius = 3.0
    return p


def cap_volume(scene: sc.Scene, voxel: float) -> float:
    """Snow volume on the sphere's upper half (above its equator, z = 1), summed with the
    one-voxel ramp Heaviside the core measures every volume with, a horizontal slab of voxel
    centres at a time. A depth raster over the footprint would also count the snow that piles
    up on the ground under the sphere's overhang, which grows for as long as snow slides off."""
    n = int(np.ceil(1.2 / voxel))
    x = voxel * np.arange(-n, n + 1)
    gx, gy = np.meshgrid(x, x, indexing="ij")
    top = scene.bounds()[1][2]
    volume = 0.0
    for k in range(int(np.ceil(1.0 / voxel)), int(np.floor(top / voxel)) + 1):
        pts = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, k * voxel)], 1)
        snow = np.clip(0.5 - scene.sample_phi(pts) / voxel, 0.0, 1.0)
        solid = np.clip(0.5 - scene.sample_solid_phi(pts) / voxel, 0.0, 1.0)
        volume += float((snow - solid).sum())
    return volume * voxel**3


def saturation(temperature: float, voxel: float, radius: float, stage_depth: float, stages: int):
    scene = scene_at(voxel)
    runs, caps = [], []
    t0 = time.perf_counter()
    measuring = 0.0  # the cap's measure, left out of the wall time
    for k in range(stages):
        st = scene.run_stage(CALM, params(stage_depth * 2.4**2, k, voxel, temperature, radius))
        log = scene.last_update_log()
        t1 = time.perf_counter()
        caps.append(cap_volume(scene, voxel))
        measuring += time.perf_counter() - t1
        runs.append(
            {
                **{
                    key: getattr(st, key)
                    for key in ("emitted", "deposited", "discarded", "left", "packed", "avalanched")
                },
                "packages": st.packages,
                "slide_packages": st.slidePackages,
                "collisions": st.collisions,
                "updates": st.updates,
                "seconds": st.seconds,
                "update_seconds": st.updateSeconds,
                "growth_passes": st.growthPasses,
                "max_slope_deg": st.maxSlopeDeg,
                "cap_volume": caps[-1],
                "update_ms_mean": 1e3
                * float(np.mean(log["write_seconds"] + log["renorm_seconds"])),
                "update_collisions": log["collisions"].tolist()[
                    :: max(1, len(log["collisions"]) // 20)
                ],
                "update_ms_sampled": (
                    1e3 * (log["write_seconds"] + log["renorm_seconds"])
                ).tolist()[:: max(1, len(log["collisions"]) // 20)],
                "packages_so_far_sampled": log["packages_so_far"].tolist()[
                    :: max(1, len(log["collisions"]) // 20)
                ],
            }
        )
        print(
            f"  T={temperature} stage {k}: {runs[-1]['seconds']:.1f}s, cap {caps[-1]:.4f} m3,"
            f" {st.packages} packages, {st.collisions} collisions,"
            f" discarded {st.discarded / st.emitted:.2%},"
            f" packed {st.packed / st.emitted:.2%},"
            f" avalanched {st.avalanched / st.emitted:.2%},"
            f" deposited {st.deposited / st.emitted:.2%},"
            f" slope {st.maxSlopeDeg:.1f}°",
            flush=True,
        )
        if k > 0 and caps[-1] - caps[-2] < 0.05 * caps[-1]:
            break  # saturated: the cap gains < 5 % per stage
    wall = time.perf_counter() - t0 - measuring
    packages = sum(r["packages"] + r["slide_packages"] for r in runs)
    return {
        "temperature": temperature,
        "voxel": voxel,
        "package_radius": radius,
        "wall_seconds": wall,
        "voxels": scene.voxel_count(),
        "packages_per_second": packages / sum(r["seconds"] for r in runs),
        "stages": runs,
        "saturated": len(runs) < stages,
    }


def update_scaling(radius: float, quick: bool):
    """Same snowfall (one batch of collisions on the sphere top), at three resolutions."""
    rows = []
    for eff in (128, 256) if quick else (128, 256, 512):
        voxel = 2.0 / eff
        t0 = time.perf_counter()
        scene = scene_at(voxel, ground_half=1.2)
        build = time.perf_counter() - t0
        p = params(400 * 4 / 3 * np.pi * radius**3, 0, voxel, -8.0, radius)
        p.source_origin, p.source_u, p.source_v = (-0.3, -0.3, 2.4), (0.6, 0, 0), (0, 0.6, 0)
        p.update_every = 100
        st = scene.run_stage(CALM, p)
        log = scene.last_update_log()
        rows.append(
            {
                "effective": eff,
                "voxel": voxel,
                "voxels": scene.voxel_count(),
                "build_seconds": build,
                "collisions": st.collisions,
                "updates": st.updates,
                "local_update_ms_per_update": 1e3 * st.updateSeconds / max(1, st.updates),
                "local_update_us_per_collision": 1e6 * st.updateSeconds / max(1, st.collisions),
                "renormalized_voxels_per_update": float(np.mean(log["renormalized_voxels"])),
                "tracker_normalize_full_ms": 1e3 * scene.time_tracker_normalize(False),
                "tracker_normalize_masked_ms": 1e3 * scene.time_tracker_normalize(True, 500),
            }
        )
        r = rows[-1]
        print(
            f"  {eff}^3: {r['voxels']} voxels, local update {r['local_update_ms_per_update']:.1f}"
            f" ms/update ({r['local_update_us_per_collision']:.0f} us/collision), "
            f"LevelSetTracker::normalize full {r['tracker_normalize_full_ms']:.0f} ms, "
            f"masked {r['tracker_normalize_masked_ms']:.0f} ms",
            flush=True,
        )
    return rows


def option(name: str, kind: type = float):
    if name not in sys.argv:
        return None
    return kind(sys.argv[sys.argv.index(name) + 1])


def main() -> None:
    global AVALANCHE_DEPTH, DEPOSITION, PACKAGE_COUNT
    quick = "--quick" in sys.argv
    only, depth = option("--temperature"), option("--avalanche-depth")
    deposition = option("--deposition", str)
    count = option("--package-count", int)
    scaling = "--no-scaling" not in sys.argv
    tag = "".join(
        [f"_T{only:g}" if only is not None else "", f"_av{depth:g}" if depth is not None else ""]
        + ([f"_{deposition}"] if deposition is not None else [])
        + ([f"_n{count}"] if count is not None else [])
        + ([] if scaling else ["_noscaling"])
    )
    if depth is not None:
        AVALANCHE_DEPTH = depth
    if deposition is not None:
        DEPOSITION = deposition
    if count is not None:
        PACKAGE_COUNT = count
    voxel, radius = 2.0 / 128, 0.05
    print(f"snow_core {sc.openvdb_version()}: sphere r=1 m, voxel {voxel:.4f} m (128^3 effective)")
    result = {
        "openvdb": sc.openvdb_version(),
        "avalanche_depth": AVALANCHE_DEPTH,
        "deposition": DEPOSITION,
        "package_count": PACKAGE_COUNT,
        "load_average": list(os.getloadavg()),
        "saturation": [],
        "update_scaling": [],
    }
    # --quick: one temperature, two stages (about 4 min at load 6 with both, half of that now).
    temperatures = (-8.0,) if quick else (-8.0, -2.0)
    for t in (only,) if only is not None else temperatures:
        result["saturation"].append(saturation(t, voxel, radius, 0.15, 2 if quick else 12))
        s = result["saturation"][-1]
        print(
            f"T={t}: wall {s['wall_seconds']:.1f}s, voxels {s['voxels']}, "
            f"{s['packages_per_second']:.0f} packages/s, saturated={s['saturated']}",
            flush=True,
        )
    if scaling:
        print("update cost vs resolution (same snowfall):")
        result["update_scaling"] = update_scaling(radius, quick)
    out = RESULTS / f"core_sphere{'_quick' if quick else ''}{tag}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"quick": quick, **result}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
