"""Avoidance methods; importing this package registers the built-in ones."""

from mecanav.planning.avoidance import apf, dwa, orca, policy, priority, priority_active, vo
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
    "apf",
    "available_planners",
    "dwa",
    "make_planner",
    "orca",
    "policy",
    "priority",
    "priority_active",
    "register_planner",
    "vo",
]
