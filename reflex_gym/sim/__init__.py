"""The simulator: a SICK S300 scanning a world and the thesis's robot base in pymunk.

* :mod:`~reflex_gym.sim.s300`: :class:`SimulatedS300`, exact ray casting with a seeded noise
  model, returning the same :class:`~reflex_gym.scan.Scan` as the real scanner.
* :mod:`~reflex_gym.sim.base`: :class:`SimulatedBase`, the rear-steered car with limit
  switches and an infrared centre mark, contacts with walls as collisions.
"""

from reflex_gym.sim.base import SimulatedBase
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300

__all__ = ["S300NoiseModel", "SimulatedBase", "SimulatedS300"]
