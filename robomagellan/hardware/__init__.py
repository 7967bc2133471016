"""Adapter: the real robot's boards over serial."""
