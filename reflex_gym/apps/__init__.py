"""The application layer: the ``reflex`` command line and the jobs it runs.

Nothing in the library (``reflex_gym``'s other packages, ``reflex_gym.agents``,
``reflex_gym.hardware``, ``reflex_gym.train``) imports from here.
"""
