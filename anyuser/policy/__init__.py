"""Policies: map one segment (and what the robot perceives) to one macro token."""

from __future__ import annotations

from anyuser.policy.base import (
    Decision,
    DecisionContext,
    Policy,
    Task,
    TaskPolicy,
    get_policy,
    policy_names,
)

__all__ = ["Decision", "DecisionContext", "Policy", "Task", "TaskPolicy", "get_policy", "policy_names"]
