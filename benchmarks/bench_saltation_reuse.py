"""Saltation on lumpy snow one wind's friction faces for four stages.

A 4 m × 2 m slab in a 3 m/s log-law wind, ground faces of 0.125 m with u* = 0.143 m/s against
u*t = 0.15 m/s (the `cube` scene's open ground) and the `tominaga` deposition law, 3 cm of snow
a stage in 5 cm packages on 2 cm voxels. The faces stay the same for every stage, as when the
coupler reuses a wind. On bare ground (stage 0) almost everything settles; on the lumpy snow of
later stages a saltation that settles where the snow cannot rest climbs on (windward slopes) or
slides down by gravity (elsewhere), so less settles and more saltates off the downwind edge.
Prints and writes, per stage, the shares deposited / left / packed and the hops.

Writes benchmarks/results/saltation_reuse.json. Usage (from the checkout root)::

    python -m benchmarks.bench_saltation_reuse [--quick]
"""

from __future__ import annotations

import argparse
import time

from benchmarks.harness.results import write_results
from tests.helpers.saltation_slab import WIND, slab_scene, slab_stage


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="two stages")
    parser.add_argument("--stages", type=int, default=4)
    args = parser.parse_args()
    stages = 2 if args.quick else args.stages
    scene = slab_scene()
    rows = []
    for stage in range(stages):
        p = slab_stage(stage)
        start = time.perf_counter()
        s = scene.run_stage(WIND, p)
        row = {k: getattr(s, k) / s.emitted for k in ("deposited", "left", "packed", "discarded")}
        row.update(stage=stage, hops=s.hops, seconds=time.perf_counter() - start)
        rows.append(row)
        print(
            f"stage {stage}: deposited {row['deposited']:.3f}, left {row['left']:.3f}, "
            f"packed {row['packed']:.3f} of the snowfall; {row['hops']} hops, "
            f"{row['seconds']:.1f} s",
            flush=True,
        )
    write_results("saltation_reuse", {"rows": rows}, args.quick)


if __name__ == "__main__":
    main()
