"""The wind: OpenFOAM runs on the snow surface, sampled onto a grid for the core."""
