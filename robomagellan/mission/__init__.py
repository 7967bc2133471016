"""The RoboMagellan run as a competition: scoring, the run report, progress."""
