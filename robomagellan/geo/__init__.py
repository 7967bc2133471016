"""Geodesy and georeferenced cost maps, shared by planner, localization and simulator."""
