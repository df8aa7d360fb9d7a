"""Avoidance methods; importing this package registers the built-in ones."""

from mecanav.planning.avoidance import priority
from mecanav.planning.avoidance.base import (
    Planner,
    PlannerContext,
    PlannerInput,
    PlannerOutput,
    available_planners,
    make_planner,
    register_planner,
)

__all__ = [
    "Planner",
    "PlannerContext",
    "PlannerInput",
    "PlannerOutput",
    "available_planners",
    "make_planner",
    "priority",
    "register_planner",
]
