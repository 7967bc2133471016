"""Recording runs as ROS 2 bags and replaying bags - the project's own and foreign ones - through the modules.

An adapter, like ``viz/``: the core never imports it. ``convert`` turns bus
messages into standard ROS messages and back, ``recorder`` writes a run's
bus into a bag, ``reader`` reads any bag (with ``mapping`` for a foreign
bag's topics), ``replay`` is the executive level that publishes a bag's
readings on the virtual clock.
"""
