"""The simulated bench's one stepping seam: the world, the RS485 line (and the sensor's own
high-rate line, the extra instruments' own lines, when there are), the motor drive and the
fault schedule, advanced together.

:meth:`EmulatedBench.step` is the bench's one sequence, whoever calls it (the virtual-clock
backend per tick, :class:`sim.emulators.RealTimeWorld` per wall-clock cycle, so also
``bench sim serve``): under ``world.lock`` the drive takes its received commands
(``service``), the world advances, the drive sends its due frames (``publish``, world time);
then the line applies world-time faults and alarms (``update``). With ``keep_truth`` the world's
blocks (the ground truth, ``/sim/motor`` and ``/sim/brake``) are kept for :meth:`take_truth`.
"""

from __future__ import annotations

import threading

from sim.emulators.fault_schedule import FaultSchedule
from sim.emulators.motor_drive import DriveEmulator
from sim.emulators.rs485_line import Rs485LineEmulator
from sim.world import World, WorldBlock


class EmulatedBench:
    """``world`` with its emulated instruments (either may be absent), stepped as one."""

    def __init__(
        self,
        world: World,
        *,
        line: Rs485LineEmulator | None = None,
        drive: DriveEmulator | None = None,
        faults: FaultSchedule | None = None,
        keep_truth: bool = False,
        sample_line: Rs485LineEmulator | None = None,
        own_lines: dict[str, Rs485LineEmulator] | None = None,
    ) -> None:
        self.world = world
        self.line = line
        self.sample_line = sample_line  # the sensor's own high-rate line, when it has one
        # the extra instruments on lines of their own: instrument name -> its line
        self.own_lines = dict(own_lines or {})
        self.drive = drive
        self.faults = faults or FaultSchedule()
        self.keep_truth = keep_truth
        self._truth: list[WorldBlock] = []
        self._truth_lock = threading.Lock()

    def step(self, n_steps: int) -> WorldBlock | None:
        """Service the drive, advance the world ``n_steps`` control steps (none: only the
        emulators' turn), publish the drive's frames, update the line. Returns the block (None
        without ``keep_truth``: none is built)."""
        world, drive = self.world, self.drive
        block = None
        with world.lock:
            if drive is not None:
                drive.service()
            if n_steps > 0 and self.keep_truth:
                block = world.advance(n_steps)
            elif n_steps > 0:
                world.advance_only(n_steps)  # no block to build: nobody keeps it
            if drive is not None:
                drive.publish()
        for line in self.lines:
            line.update()
        if block is not None and self.keep_truth:
            with self._truth_lock:
                self._truth.append(block)
        return block

    def step_to(self, seconds: float) -> None:
        """:meth:`step` up to world time ``seconds`` (nothing when the world is there), in
        steps no longer than the drive's shortest frame period: its frames come at their own
        rate in world time also when the caller's ticks are slower (a 20 Hz host still sees
        DRIVE_POWER every 10 ms, as from a real drive)."""
        target = self.world.steps_for(seconds)
        chunk = self._frame_steps()
        while (steps := target - self.world.step_count) > 0:
            self.step(min(steps, chunk) if chunk else steps)

    def _frame_steps(self) -> int:
        """Control steps in the drive's shortest frame period (0: no drive, no limit)."""
        if self.drive is None or not self.drive.periods_s:
            return 0
        return max(1, self.world.steps_for(min(self.drive.periods_s.values())))

    def take_truth(self) -> list[WorldBlock]:
        """The blocks kept since the last call (``keep_truth``), oldest first."""
        with self._truth_lock:
            blocks, self._truth = self._truth, []
        return blocks

    @property
    def lines(self) -> tuple[Rs485LineEmulator, ...]:
        """The RS485 lines there are: the shared one, the sensor's own, then the extra
        instruments' own."""
        return (*(line for line in (self.line, self.sample_line) if line is not None),
                *self.own_lines.values())

    def start(self, *, in_caller: bool = False) -> EmulatedBench:
        """Open the lines' ptys and start serving them (their ``path`` exists from here).
        ``in_caller``: no serving threads; the lines' clients serve them in their own thread
        (``Rs485LineEmulator.serve_turn``: the virtual clock)."""
        for line in self.lines:
            if in_caller:
                line.open()
            else:
                line.start()
        return self

    def stop(self) -> None:
        """Stop serving the lines and remove their ptys (always safe to call)."""
        for line in self.lines:
            line.stop()

    def close(self) -> None:
        """:meth:`stop`, then shut the drive's bus down (the bench owns it from here)."""
        self.stop()
        if self.drive is not None:
            self.drive.bus.shutdown()
