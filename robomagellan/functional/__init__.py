"""Functional level: the modules (planner, localization, trajectory, vision, approach)."""
