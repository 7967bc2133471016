"""Organizational level: the behaviour language and the state-machine controller."""
