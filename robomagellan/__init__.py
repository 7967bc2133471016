"""robomagellan: a reprogrammable navigation framework for RoboMagellan robots.

Three levels (thesis "Uma Arquitetura de Navegação para Robôs Móveis", 2017):
``organizational`` (the behaviour-file state machine), ``functional`` (the
modules: planner, localization, trajectory, vision, approach) and
``executive`` (the conversion layer over the simulator or the real boards),
all hosted by the asyncio ``runtime``.
"""

__version__ = "0.1.0"
