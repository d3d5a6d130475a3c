"""The stage loop: snow surface -> wind (solved or reused) -> erosion -> core -> outputs."""
