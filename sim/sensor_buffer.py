"""The torque sensor's buffer of its recent internal samples, as a real high-rate sensor keeps
them: a ring of the newest samples, each with its index (samples since power-up, the same count
as the sensor's ``sample_counter``), so a master reading it can tell new samples from old ones
and see a gap as an index jump."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SampleWindow:
    """The newest samples of the buffer, newest first: ``newest_index`` is the index of row 0,
    row ``i`` is sample ``newest_index - i``. Fewer rows than asked when fewer were taken."""

    newest_index: int
    torque_nm: FloatArray
    speed_rad_s: FloatArray


class SampleBuffer:
    """A ring of the newest ``capacity`` samples (torque, speed) and the count taken so far."""

    def __init__(self, capacity: int = 4096) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self._torque = np.zeros(capacity)
        self._speed = np.zeros(capacity)
        self.count = 0  # samples taken since power-up: the index of the newest one

    def extend(self, torque_nm: FloatArray, speed_rad_s: FloatArray) -> None:
        """Append samples (oldest first)."""
        n = len(torque_nm)
        if n > self.capacity:
            self.count += n - self.capacity
            torque_nm, speed_rad_s, n = torque_nm[-self.capacity:], speed_rad_s[-self.capacity:], \
                self.capacity
        start = self.count % self.capacity
        first = min(n, self.capacity - start)  # up to the ring's end, the rest from its start
        self._torque[start:start + first] = torque_nm[:first]
        self._speed[start:start + first] = speed_rad_s[:first]
        self._torque[:n - first] = torque_nm[first:]
        self._speed[:n - first] = speed_rad_s[first:]
        self.count += n

    def newest(self, k: int) -> SampleWindow:
        """The newest ``k`` samples (at most what was taken and what the ring holds)."""
        n = max(0, min(k, self.count, self.capacity))
        end = self.count % self.capacity  # the slot after the newest
        if n <= end:  # newest first, copied (the ring is written on)
            return SampleWindow(self.count, self._torque[end - n:end][::-1].copy(),
                                self._speed[end - n:end][::-1].copy())
        wrap = self.capacity - (n - end)  # the older ones from the ring's end
        return SampleWindow(self.count,
                            np.concatenate((self._torque[:end][::-1], self._torque[wrap:][::-1])),
                            np.concatenate((self._speed[:end][::-1], self._speed[wrap:][::-1])))
