"""Scenario families: seeded generators of many variations of one situation, and suites.

Importing this package registers the built-in families (one module each): ``crossing``,
``oblique``, ``head_on``, ``overtaking``, ``overtaken``, ``multi``, ``static_clutter``,
``circle_crossing``, ``patrol``, ``paper`` and ``faults``. :mod:`~mecanav.scenario.families.base` holds the
registry, the :class:`Episode` and the suites.
"""

from mecanav.scenario.families import (
    circle_crossing,
    crossing,
    faults,
    head_on,
    multi,
    oblique,
    overtaken,
    overtaking,
    paper,
    patrol,
    static_clutter,
)
from mecanav.scenario.families.base import (
    FAMILIES,
    SUITES,
    Episode,
    Family,
    Suite,
    available_families,
    family_entry,
    make_family,
    register_family,
)
from mecanav.scenario.families.crossing import (
    Crossing,
    crossing_scenario,
    crossing_sweep,
    straight_base,
)

__all__ = [
    "FAMILIES",
    "SUITES",
    "Crossing",
    "Episode",
    "Family",
    "Suite",
    "available_families",
    "circle_crossing",
    "crossing",
    "crossing_scenario",
    "crossing_sweep",
    "family_entry",
    "faults",
    "head_on",
    "make_family",
    "multi",
    "oblique",
    "overtaken",
    "overtaking",
    "paper",
    "patrol",
    "register_family",
    "static_clutter",
    "straight_base",
]
