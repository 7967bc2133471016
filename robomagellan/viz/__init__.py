"""Adapter: rerun viewing and recordings."""
