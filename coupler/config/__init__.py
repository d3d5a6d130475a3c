"""``constant/snowProperties``: the keys (defined once in ``schema``), their checks, reading and
writing, and the docs' key table.

Usage::

    from coupler.config import load_properties
    props = load_properties(Path("mycase"))
    props.wind.speed, props.packages.radius, props.objects["ground"].surface
"""

from coupler.case.layout import PROPERTIES_FILE
from coupler.config.checks import SnowPropertiesError, Vector
from coupler.config.io import (
    edit_properties,
    load_properties,
    parse_properties,
    to_dict,
    write_properties,
)
from coupler.config.schema import (
    DEPOSITION_LAWS,
    SOLVERS,
    Erosion,
    LevelSet,
    Loads,
    Packages,
    Snowfall,
    SnowObject,
    SnowProperties,
    Source,
    Wind,
    WindStage,
)

__all__ = [
    "DEPOSITION_LAWS",
    "PROPERTIES_FILE",
    "SOLVERS",
    "Erosion",
    "LevelSet",
    "Loads",
    "Packages",
    "SnowObject",
    "SnowProperties",
    "SnowPropertiesError",
    "Snowfall",
    "Source",
    "Vector",
    "Wind",
    "WindStage",
    "edit_properties",
    "load_properties",
    "parse_properties",
    "to_dict",
    "write_properties",
]
