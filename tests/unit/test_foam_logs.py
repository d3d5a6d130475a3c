"""OpenFOAM logs read as they are written: divergence, the solver summary, fatal errors."""

from coupler.wind.foam_run import DivergenceWatch, fatal_message, solver_summary


def test_divergence_watch():
    watch = DivergenceWatch(u_limit=100.0)
    ok = "smoothSolver:  Solving for Ux, Initial residual = 0.1, Final residual = 0.01, No It 2"
    assert watch(ok) is None
    assert watch("    min/max(mag(U)) = 0 12.5") is None
    assert "max|U|" in watch("    min/max(mag(U)) = 0 1.5e+04")
    assert "nan" in watch(ok.replace("0.1,", "nan,"))
    assert "initial residual" in watch(ok.replace("0.1,", "1e+12,"))
    assert "continuity" in watch(
        "time step continuity errors : sum local = 1e+09, global = 1, cumulative = 1"
    )


def test_solver_summary_and_fatal_message(tmp_path):
    log = tmp_path / "log.simpleFoam"
    log.write_text(
        "Time = 1\n"
        "smoothSolver:  Solving for Ux, Initial residual = 1, Final residual = 0.1, No It 1\n"
        "GAMG:  Solving for p, Initial residual = 0.5, Final residual = 0.01, No Iterations 3\n"
        "Time = 2\n"
        "smoothSolver:  Solving for Ux, Initial residual = 1e-05, Final residual = 1e-6, No It 1\n"
        "GAMG:  Solving for p, Initial residual = 2e-4, Final residual = 1e-6, No Iterations 3\n"
        "GAMG:  Solving for p, Initial residual = 1e-5, Final residual = 1e-7, No Iterations 3\n"
        "\nSIMPLE solution converged in 2 iterations\n"
    )
    summary = solver_summary(log)
    assert summary.iterations == 2 and summary.converged
    assert summary.residuals == {"Ux": 1e-05, "p": 2e-4}  # first solve of each field
    text = "x\n--> FOAM FATAL ERROR: \nUnknown patchField type foo\n\n    From somewhere\n"
    assert "Unknown patchField type foo" in fatal_message(text)
    assert fatal_message("all good") is None
