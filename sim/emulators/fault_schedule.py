"""The fault schedule the emulators ask, in world time: which configured fault hits a device
now, which reply it changes and how (``faulty_reply``). The faults themselves, and which kinds
apply to which device, are the config's ``[[faults]]`` (``sim.faults.FaultSpec``); the
schedule needs only what a fault says (:class:`Fault`), so the emulators never import the
config vocabulary that is built from them."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

from wire.crc import with_crc
from wire.rtu_frames import Request, exception_reply

REPLY_FAULTS = (
    "no_reply", "late_reply", "corrupt_crc", "truncated_frame", "wrong_unit_id",
    "exception_response",
)


class Fault(Protocol):
    """One configured fault as the schedule reads it (``sim.faults.FaultSpec`` is one)."""

    @property
    def device(self) -> str: ...
    @property
    def kind(self) -> str: ...
    @property
    def target(self) -> str: ...
    @property
    def count(self) -> int | None: ...
    @property
    def delay_s(self) -> float | None: ...
    @property
    def keep_bytes(self) -> int | None: ...
    @property
    def unit_id(self) -> int | None: ...
    @property
    def code(self) -> int | None: ...
    @property
    def speed_rad_s(self) -> float | None: ...
    @property
    def temperature_c(self) -> float | None: ...

    def active(self, t_s: float) -> bool: ...


@dataclass(frozen=True)
class ReplyAction:
    """What the device sends instead of its normal reply: None is silence."""

    frame: bytes | None
    delay_s: float = 0.0


class FaultSchedule:
    """The configured faults, asked by the emulators with the world time.

    Their windows count from world time 0, or, ``held``, from the last :meth:`arm` (none is
    active before it): ``bench sim serve --faults-on-signal`` arms them at each SIGUSR1, so that
    a client opens the windows when it is ready (its run under way)."""

    def __init__(self, faults: Iterable[Fault] = (), *, held: bool = False) -> None:
        self.faults = tuple(faults)
        self._replies_hit: dict[int, int] = {}
        self._origin_s: float | None = None if held else 0.0
        self.generation = 0  # arms so far: a latching fault fires once per arming

    def arm(self, t_s: float) -> None:
        """Start the windows again from world time ``t_s`` (and the replies they counted)."""
        self._replies_hit = {}
        self.generation += 1
        self._origin_s = t_s

    def is_active(self, fault: Fault, t_s: float) -> bool:
        """``fault`` is active at world time ``t_s`` (its window counted from the origin)."""
        origin = self._origin_s
        return origin is not None and fault.active(t_s - origin)

    def active(self, device: str, kind: str, t_s: float) -> Fault | None:
        for fault in self.faults:
            if fault.target == device and fault.kind == kind and self.is_active(fault, t_s):
                return fault
        return None

    def reply_fault(self, device: str, t_s: float) -> Fault | None:
        """The reply fault hitting this reply of ``device`` (and count it), if any."""
        for index, fault in enumerate(self.faults):
            if fault.target != device or fault.kind not in REPLY_FAULTS \
                    or not self.is_active(fault, t_s):
                continue
            hits = self._replies_hit.get(index, 0)
            if fault.count is not None and hits >= fault.count:
                continue
            self._replies_hit[index] = hits + 1
            return fault
        return None


def faulty_reply(fault: Fault, request: Request, reply: bytes) -> ReplyAction:
    """The frame a device sends under a reply fault, instead of ``reply``."""
    if fault.kind == "no_reply":
        return ReplyAction(None)
    if fault.kind == "late_reply":
        return ReplyAction(reply, fault.delay_s or 0.0)
    if fault.kind == "corrupt_crc":
        return ReplyAction(reply[:-1] + bytes((reply[-1] ^ 0xA5,)))
    if fault.kind == "truncated_frame":
        keep = 3 if fault.keep_bytes is None else fault.keep_bytes
        return ReplyAction(reply[: min(keep, len(reply) - 1)] or None)
    if fault.kind == "wrong_unit_id":
        unit = fault.unit_id if fault.unit_id is not None else request.unit % 247 + 1
        return ReplyAction(with_crc(bytes((unit,)) + reply[1:-2]))
    if fault.kind == "exception_response":
        return ReplyAction(exception_reply(request.unit, request.function, fault.code or 4))
    raise ValueError(f"{fault.kind} is not a reply fault")
