"""The ``snowdrift`` command line: one subcommand per job on a case directory."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from coupler.case.surfaces import SurfaceError
from coupler.config import SnowPropertiesError
from coupler.errors import RunError
from coupler.wind.foam_run import FoamError

log = logging.getLogger("snowdrift")


def cmd_new(args: argparse.Namespace) -> int:
    from coupler.case.layout import install_template, is_case
    from coupler.case.scenes import write_scene

    case_dir = Path(args.case)
    if is_case(case_dir) and not args.force:
        log.error("%s is already a case; use --force to overwrite its inputs", case_dir)
        return 2
    scene = write_scene(case_dir, args.scene)
    install_template(case_dir)  # a case is an OpenFOAM case too
    log.info("wrote scene %r into %s: %s", args.scene, case_dir, scene.description)
    return 0


def cmd_clean(args: argparse.Namespace) -> int:
    from coupler.case.layout import clean_case, is_case

    case_dir = Path(args.case)
    if not is_case(case_dir):
        log.error("%s is not a Snowdrift case (no constant/snowProperties)", case_dir)
        return 2
    from coupler.case.lock import case_lock

    with case_lock(case_dir, "clean"):
        removed = clean_case(case_dir)
    log.info("removed %d generated entries from %s", len(removed), case_dir)
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from coupler.case.checks import check_ranks
    from coupler.loop.stages import run_case

    if args.np < 1:
        log.error("--np must be at least 1, got %d", args.np)
        return 2
    check_ranks(args.np)
    run_case(Path(args.case), np=args.np, resume=args.resume, trace=args.trace)
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from coupler.output.render import render_case

    if args.flakes:
        from coupler.flakes.render import render_flakes

        render_flakes(Path(args.case))
        return 0
    render_case(Path(args.case))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from coupler.output.report import report_case

    if not args.gap > 0:
        log.error("--gap must be positive [m], got %g", args.gap)
        return 2
    report_case(Path(args.case), gap=args.gap)
    return 0


def cmd_flakes(args: argparse.Namespace) -> int:
    from coupler.flakes.animate import run_flakes

    if args.frames < 1 or args.count < 1 or not args.fps > 0 or args.np < 1:
        log.error("--frames, --count and --np must be at least 1 and --fps positive")
        return 2
    from coupler.case.checks import check_ranks

    check_ranks(args.np)
    run_flakes(
        Path(args.case),
        frames=args.frames,
        fps=args.fps,
        count=args.count,
        seed=args.seed,
        merged=args.merged,
        frozen=args.frozen,
        np_ranks=args.np,
        spinup=args.spinup,
    )
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from coupler.bench import run_benchmarks

    return 1 if run_benchmarks(quick=args.quick, stress=args.stress, only=args.only) else 0


def cmd_keys(args: argparse.Namespace) -> int:
    from coupler.config.table import markdown, rows

    if args.markdown:
        sys.stdout.write(markdown())
        return 0
    for path, kind, default, valid, unit, meaning in rows():
        unit = f" [{unit}]" if unit else ""
        print(f"{path:36} {default:>12}{unit}  {kind}, {valid or 'any'}: {meaning}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from coupler.case.scenes import scene_names

    parser = argparse.ArgumentParser(
        prog="snowdrift",
        description="Wind-driven snow accumulation: OpenFOAM wind, OpenVDB snow level sets.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("new", help="write a built-in scene as a new case directory")
    p.add_argument("case", help="case directory to create")
    p.add_argument("--scene", required=True, choices=scene_names(), help="built-in scene")
    p.add_argument("--force", action="store_true", help="overwrite an existing case's inputs")
    p.set_defaults(func=cmd_new)

    p = sub.add_parser("run", help="run the snow stages of a case")
    p.add_argument("case")
    p.add_argument("--np", type=int, default=1, help="MPI ranks for OpenFOAM (default 1)")
    p.add_argument("--resume", action="store_true", help="continue after the last complete stage")
    p.add_argument("--trace", action="store_true", help="also write packages.vtp per stage")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("render", help="write PNG pictures of a case's snow and wind")
    p.add_argument("case")
    p.add_argument("--flakes", action="store_true", help="render the snowflake frames")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser(
        "report", help="roof loads at each roof step beside ASCE 7-16 and EN 1991-1-3"
    )
    p.add_argument("case")
    p.add_argument(
        "--gap", type=float, default=1.0, help="roof edges closer than this form a step [m] (1)"
    )
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("flakes", help="animate falling snowflakes over the final snow")
    p.add_argument("case")
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--count", type=int, default=10000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--merged", action="store_true", help="also write one merged mesh per frame")
    p.add_argument("--frozen", action="store_true", help="use the last stage's steady wind")
    p.add_argument("--np", type=int, default=1, help="MPI ranks for pisoFoam (default 1)")
    p.add_argument("--spinup", type=float, default=0.0, help="seconds of flow before frame 0")
    p.set_defaults(func=cmd_flakes)

    p = sub.add_parser("bench", help="run the benchmarks in benchmarks/")
    p.add_argument("--quick", action="store_true", help="the subset that runs in under 15 min")
    p.add_argument("--stress", action="store_true", help="also run every numerical stress test")
    p.add_argument("--only", help="run only benchmarks whose name contains this")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("keys", help="list every snowProperties key with default and range")
    p.add_argument("--markdown", action="store_true", help="as the table of docs/keys.md")
    p.set_defaults(func=cmd_keys)

    p = sub.add_parser("clean", help="remove what runs wrote, keep the inputs")
    p.add_argument("case")
    p.set_defaults(func=cmd_clean)

    from coupler.study.cli import add_parser as add_study_parser

    add_study_parser(sub, scene_names())
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(message)s",
        datefmt="%H:%M:%S",
    )
    try:
        return args.func(args)
    except (
        SnowPropertiesError,
        SurfaceError,
        RunError,
        FoamError,
        FileNotFoundError,
    ) as error:
        log.error("%s", error)
        return 2
    except OSError as error:  # disk full, permissions: the user can act on these
        log.error(
            "%s. Outputs of completed stages are intact; fix the cause and continue with "
            "`snowdrift run CASE --resume`",
            error,
        )
        return 2
    except KeyboardInterrupt:
        log.error("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
