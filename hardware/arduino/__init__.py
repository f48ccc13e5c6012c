"""The Arduino UNO base: the line protocol (pure functions), the host driver
:class:`ArduinoBase` (implements :class:`reflex_gym.backend.Base`), and the simavr
harness that runs the real firmware for tests and rehearsals."""
