"""Snowdrift coupler: case I/O, scenes, OpenFOAM driver, sampling, stage loop, CLI."""
