"""Motion: how the robot gets from one observation point to the next.

* :mod:`~reflex_gym.motion.paths`: A* paths over the known free space.
* :mod:`~reflex_gym.motion.turns`: K-turns for a car that cannot turn on the spot.
* :mod:`~reflex_gym.motion.robot_system`: the robot system: scanner, base, localization and
  map on one clock, moving the thesis's way.
"""
