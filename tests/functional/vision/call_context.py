"""A stand-in for the controller's call site, for testing actions and conditions directly."""

from __future__ import annotations

from robomagellan.runtime import Runtime


class Context:
    """What an action or condition sees of the controller: modules by name, warnings collected."""

    def __init__(self, runtime: Runtime) -> None:
        self.runtime = runtime
        self.warnings: list[str] = []

    def module(self, name: str):
        return self.runtime.module(name)

    def warn(self, message: str) -> None:
        self.warnings.append(message)
