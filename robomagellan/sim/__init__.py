"""Adapter: the pymunk world standing in for the robot's hardware."""
