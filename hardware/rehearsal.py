"""A rehearsal of ``reflex deploy`` without hardware: the real firmware in simavr moves a
simulated robot, and an emulated S300 serves real telegrams from where it moved.

:class:`RehearsalRig` runs three things:

* the reflex-base firmware in simavr (:class:`reflex_gym.hardware.arduino.simavr.SimulatedArduino`),
  whose UART is a pty: the ``--base`` port;
* a physics thread (100 Hz, real time): the harness reports the drive duty and the steering
  angle the firmware's motor outputs produced, and the pymunk base of the simulator moves by
  them (walls and obstacles collide);
* an S300 emulator (:class:`reflex_gym.hardware.s300.emulator.S300Emulator`) writing protocol 1.03
  telegrams at 25 Hz into a second pty, scanned from the simulated robot's pose: the
  ``--lidar`` port.

``reflex emulate s300 --world NAME`` serves only the scanner (the robot stands at the start).
"""

from __future__ import annotations

import math
import os
import threading
import time
import tty

from reflex_gym.geometry import Pose2D
from reflex_gym.hardware.arduino.simavr import SimulatedArduino
from reflex_gym.hardware.s300.emulator import S300Emulator
from reflex_gym.robot import RobotParameters
from reflex_gym.sim.base import SimulatedBase
from reflex_gym.sim.s300 import SimulatedS300
from reflex_gym.world.model import World

__all__ = ["PtyPort", "RehearsalRig", "open_pty"]


class PtyPort:
    """The master side of a pty as a minimal write-only port for the emulator."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self.fd, view)
            view = view[n:]
        return len(data)

    def flush(self) -> None:
        """Nothing to flush: ``os.write`` is unbuffered."""

    def close(self) -> None:
        os.close(self.fd)


def open_pty() -> tuple[PtyPort, str]:
    """A new pty: the master as a port, and the slave's device path (for pyserial)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    # the slave stays open here so the master never reads EOF before a client opens it
    return PtyPort(master), path


class RehearsalRig:
    """The firmware in simavr moving a simulated robot, and an emulated S300 (module
    docstring). Context manager; ``base_port`` and ``lidar_port`` are the two device paths.

    Args:
        world: the simulated world (reflectors needed: the robot localizes).
        params: the robot.
        seed: the scanner's noise seed.
    """

    def __init__(self, world: World, params: RobotParameters | None = None, seed: int = 0) -> None:
        self.world = world
        self.params = params or RobotParameters()
        self.arduino = SimulatedArduino()
        self.base_port = self.arduino.pty
        self.sim_base = SimulatedBase(world, self.params, physics_dt_s=0.01)
        self.sensor = SimulatedS300(world, mount=self.params.sensor_mount, seed=seed)
        # the first scan compiles the ray caster (seconds on a fresh installation): before the
        # clock starts, not while the host waits for its first telegram
        self.sensor.scan_at(self.sim_base.pose)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._pty, self.lidar_port = open_pty()
        self.emulator = S300Emulator(self.sensor, self.true_pose)
        self._physics = threading.Thread(
            target=self._physics_loop, name="rehearsal-physics", daemon=True
        )
        self._physics.start()
        self.emulator.start(self._pty)

    def true_pose(self) -> Pose2D:
        """The simulated robot centre (world frame)."""
        with self._lock:
            return self.sim_base.pose

    @property
    def collisions(self) -> int:
        return self.sim_base.collisions

    def _physics_loop(self) -> None:
        dt = 0.01
        next_t = time.monotonic()
        while not self._stop.is_set():
            st = self.arduino.state
            if st is not None:
                with self._lock:
                    b = self.sim_base
                    b.steer_direction = 0  # the firmware's motor drives the angle (harness)
                    b.steer_angle_rad = math.radians(st.steer_deg)
                    b.drive_command = max(-1.0, min(1.0, st.drive))
                    b.advance(dt)
            next_t += dt
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()

    def close(self) -> None:
        self._stop.set()
        self.emulator.stop()
        self._physics.join(timeout=1.0)
        self.arduino.close()
        try:
            self._pty.close()
        except OSError:
            pass

    def __enter__(self) -> RehearsalRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
