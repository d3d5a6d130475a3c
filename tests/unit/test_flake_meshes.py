"""Snowflake templates (§3.3.3): layer counts, triangles per layer, nothing floating free."""

import math

import pytest

from coupler.flakes.meshes import (
    LAYER_RADIUS,
    build_templates,
    connected_components,
    flake_radius,
    templates_polydata,
)


@pytest.mark.parametrize(("temperature", "per_layer"), [(-12.0, 10), (-3.0, 10), (-0.5, 40)])
def test_templates_follow_the_layer_rule(temperature, per_layer):
    templates = build_templates(temperature, count=256, seed=3)
    assert len(templates) == 256
    layers = math.ceil(flake_radius(temperature) / LAYER_RADIUS)
    for template in templates:
        for mesh in (template.opaque, template.translucent):
            assert len(mesh.triangles) == layers * per_layer
            assert connected_components(mesh) == 1
            radius = (mesh.points[:, :2] ** 2).sum(axis=1) ** 0.5
            assert radius.max() <= template.radius * (1 + 1e-6)
    # Two meshes per flake are drawn separately, so they differ.
    assert (templates[0].opaque.points != templates[0].translucent.points).any()


def test_templates_polydata_labels_every_cell():
    templates = build_templates(-3.0, count=4, seed=1)
    poly = templates_polydata(templates)
    assert set(poly.cell_data["template"]) == {0, 1, 2, 3}
    assert set(poly.cell_data["part"]) == {0, 1}
    assert poly.n_cells == sum(
        len(t.opaque.triangles) + len(t.translucent.triangles) for t in templates
    )
