"""reflex-gym: exploration and map making with a SICK S300 and retro-reflectors.

The simulation modules (worlds, the simulated S300, occupancy mapping) are plain numpy code;
the Gymnasium environment composes them.
"""

__version__ = "0.1.0"
