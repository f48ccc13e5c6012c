"""reflex-gym: exploration and map making with a SICK S300 and retro-reflectors.

The simulation modules (worlds, the simulated S300, localization, occupancy mapping, the
robot system) are plain numpy/numba code that never imports gymnasium; the environment in
``reflex_gym.envs`` composes them. Importing the package registers the environment ids.
"""

__version__ = "0.1.0"

from gymnasium.envs.registration import register as _register

#: the registered environment ids (``gymnasium.make`` works after ``import reflex_gym``)
ENV_IDS = (
    "reflex_gym/Explore-v0",
    "reflex_gym/ExploreFast-v0",
    "reflex_gym/ExploreKinematic-v0",
    "reflex_gym/ExploreGenerated-v0",
)

_register(
    id="reflex_gym/Explore-v0",
    entry_point="reflex_gym.envs.explore:ExploreEnv",
    max_episode_steps=60,
)
_register(
    id="reflex_gym/ExploreFast-v0",
    entry_point="reflex_gym.envs.explore:ExploreEnv",
    max_episode_steps=60,
    kwargs={"fidelity": "fast"},
)
_register(
    id="reflex_gym/ExploreKinematic-v0",
    entry_point="reflex_gym.envs.explore:ExploreEnv",
    max_episode_steps=60,
    kwargs={"fidelity": "kinematic"},
)
_register(
    id="reflex_gym/ExploreGenerated-v0",
    entry_point="reflex_gym.envs.explore:ExploreEnv",
    max_episode_steps=60,
    kwargs={"fidelity": "fast", "world": "generate:any"},
)
