"""Studies: many runs of one base case (wind directions, seeds, variants) on a Dask cluster.

A study directory is an ordinary case (the base case) plus ``system/studyDict``, which says
what varies. Each member is an ordinary case directory under ``STUDY/members/``; the
combined maps go to ``STUDY/results/``.

Usage::

    from coupler.study.members import prepare_members
    from coupler.study.runner import run_study
    from coupler.study.combine import write_results

    run_study(Path("mystudy"), np=1)          # LocalCluster sized to the machine
    write_results(Path("mystudy"))            # mean/std, frequency-weighted, envelope
"""
