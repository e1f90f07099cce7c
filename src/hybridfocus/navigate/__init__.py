"""hybridfocus.navigate: navigation goals toward what is new (L1)."""

from .goals import CuriosityGoals, GoalDecision, is_clear, standoff_goal

__all__ = ["CuriosityGoals", "GoalDecision", "is_clear", "standoff_goal"]
