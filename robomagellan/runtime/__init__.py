"""The runtime kernel: clock, bus, messages, modules and their supervision."""

from .bus import Bus, BusError, Latest, Publisher, Subscription, TopicTypeError
from .clock import Clock, Rate, SimulationStalled, VirtualTimeLoop
from .module import Module, ModuleFailed, ModuleStatus
from .params import REQUIRED, Param, ParameterError, ParamSet, ParamType
from .runtime import ModuleNotRunning, Runtime

__all__ = [
    "Bus", "BusError", "Clock", "Latest", "Module", "ModuleFailed", "ModuleNotRunning",
    "ModuleStatus", "Param", "ParamSet", "ParamType", "ParameterError", "Publisher", "REQUIRED",
    "Rate", "Runtime", "SimulationStalled", "Subscription", "TopicTypeError", "VirtualTimeLoop",
]
