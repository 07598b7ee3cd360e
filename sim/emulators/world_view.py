"""What the emulated instruments see of the simulated world: a small typed interface.

``sim.world.World`` is one; the emulators need nothing else of it (a test may pass any object
with these members). Callers of the emulators hold ``lock`` while another thread may advance.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from typing import TYPE_CHECKING, Any, Protocol

from wire.registers import LoadMode

if TYPE_CHECKING:  # types only: the emulators' classes load without the world's kernel
    from sim.world import SampleWindow, SensorReading, WorldState


class WorldView(Protocol):
    """The world as an emulated instrument reads and commands it."""

    @property
    def lock(self) -> AbstractContextManager[Any]:
        """Held while reading or commanding when another thread may advance the world."""
        ...

    @property
    def time_s(self) -> float:
        """World time now (s)."""
        ...

    def sensor(self) -> SensorReading:
        """The torque sensor's latest internal sample."""
        ...

    def sensor_samples(self, count: int) -> SampleWindow:
        """The torque sensor's newest ``count`` internal samples, newest first."""
        ...

    def snapshot(self) -> WorldState:
        """The state now (speeds, torques, currents, temperatures, flows)."""
        ...

    def set_drive(self, enabled: bool, speed_reference_rad_s: float) -> None:
        """The motor drive's command: enabled, speed reference (from the next step)."""
        ...

    def set_load(self, mode: LoadMode, setpoint: float, ramp_rate: float | None = None) -> None:
        """The load controller's command (from the next step)."""
        ...
