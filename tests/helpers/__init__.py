"""Shared test helpers: closed meshes, test solids, small wind cases, volume checks."""
