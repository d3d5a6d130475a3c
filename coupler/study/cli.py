"""``snowdrift study new|run|report``: the command line of studies."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

log = logging.getLogger("snowdrift")


def cmd_new(args: argparse.Namespace) -> int:
    from coupler.study.dictionary import STUDY_DICT, template_text
    from coupler.study.members import base_bearing
    from coupler.study.project import (
        atomic_path,
        install_template,
        is_case,
        load_properties,
        write_scene,
    )

    study = Path(args.study)
    if (is_case(study) or (study / STUDY_DICT).exists()) and not args.force:
        log.error("%s is already a case or study; use --force to overwrite its inputs", study)
        return 2
    scene = write_scene(study, args.scene)
    install_template(study)
    props = load_properties(study)
    windy = props.wind.solver != "none"
    bearing = base_bearing(props) if windy else 0.0
    with atomic_path(study / STUDY_DICT) as tmp:
        tmp.write_text(template_text(bearing, props.wind.speed, props.seed, windy))
    log.info("wrote study of scene %r into %s: %s", args.scene, study, scene.description)
    log.info("edit %s, then `snowdrift study run %s`", study / STUDY_DICT, study)
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from coupler.study.runner import run_study

    report = run_study(
        Path(args.study),
        np=args.np,
        hosts=Path(args.hosts) if args.hosts else None,
        scheduler=args.scheduler,
        workers=args.workers,
    )
    ran = len(report.done) + len(report.failed)
    log.info(
        "study %s: %d member(s) run in %.0f s on %d worker(s), %d already complete, %d failed",
        args.study,
        ran,
        report.wall,
        report.workers,
        len(report.skipped),
        len(report.failed),
    )
    if report.failed:
        log.error(
            "failed: %s. Fix the cause and run `snowdrift study run %s` again (it continues them)",
            ", ".join(report.failed),
            args.study,
        )
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from coupler.study.combine import format_table, write_results

    summary = write_results(Path(args.study), pictures=not args.no_pictures)
    for variant, info in summary["variants"].items():
        log.info(
            "%s: %d members, frequency-weighted volume %.4g m³, max %.3g m, envelope max %.3g m",
            variant,
            len(info["members"]),
            info["weighted_volume_m3"],
            info["weighted_max_m"],
            info["envelope_max_m"],
        )
    if summary["roofs"]:
        print(format_table(summary["roofs"]))
    log.info("results in %s", Path(args.study) / "results")
    return 0


def add_parser(sub: argparse._SubParsersAction, scene_names: list[str]) -> None:
    """``snowdrift study …`` under the main parser's subcommands."""
    study = sub.add_parser("study", help="many runs of one case: directions, seeds, variants")
    ssub = study.add_subparsers(dest="study_command", required=True, metavar="STUDY_COMMAND")

    p = ssub.add_parser("new", help="write a built-in scene as a study (base case + studyDict)")
    p.add_argument("study", help="study directory to create")
    p.add_argument("--scene", required=True, choices=scene_names, help="built-in scene")
    p.add_argument("--force", action="store_true", help="overwrite an existing study's inputs")
    p.set_defaults(func=cmd_new)

    p = ssub.add_parser("run", help="run the members not complete yet on a Dask cluster")
    p.add_argument("study")
    p.add_argument("--np", type=int, default=1, help="MPI ranks per member's CFD (default 1)")
    p.add_argument("--hosts", help="Open MPI hostfile for the CFD ranks (mpirun --hostfile)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://HOST:8786)")
    p.add_argument(
        "--workers", type=int, help="LocalCluster workers (default: cores // np, the most that fit)"
    )
    p.set_defaults(func=cmd_run)

    p = ssub.add_parser("report", help="combine the members into STUDY/results/")
    p.add_argument("study")
    p.add_argument("--no-pictures", action="store_true", help="maps and table only, no PNGs")
    p.set_defaults(func=cmd_report)
