"""Evaluation: metrics and figures over rollouts and device logs."""
