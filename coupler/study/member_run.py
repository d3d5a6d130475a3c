"""``python -m coupler.study.member_run CASE --np N``: one member's run, as a study starts it.

The same as ``snowdrift run CASE --resume --np N`` (it calls the stage loop's ``run_case``),
with the progress bars off so that ``MEMBER/log.snowdrift`` holds the log lines only.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from coupler.study.project import FoamError, RunError, SnowPropertiesError, SurfaceError

log = logging.getLogger("snowdrift")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coupler.study.member_run")
    parser.add_argument("case")
    parser.add_argument("--np", type=int, default=1)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s", datefmt="%H:%M:%S"
    )
    from coupler.study.project import run_case

    try:
        run_case(Path(args.case), np=args.np, resume=True, show_progress=False)
    except (SnowPropertiesError, SurfaceError, RunError, FoamError, OSError) as error:
        log.error("%s", error)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
