"""A generic emulated instrument: any device profile served from the simulated world.

Each value of the profile is bound to a world signal (a ``WorldState`` field, or one of the
derived ``SIGNALS``), a constant, or a raw word, with optional seeded Gaussian noise around it
(``Binding``). Unbound values get a default: a few well-known names follow the world (torque,
speed, DC voltage, current and power), the rest a constant (0, or the lowest raw value the
profile allows; an enum its first name; a scale register its finest scale). Values are encoded
as the profile says (type, word and byte order, a scale set by another register), saturating at
the raw limits. Coils and discrete inputs (functions 01/02) are served as bits; every function
has an image of its own, as on a real device (the MB8ART's input register 0 and discrete input 0
are two things).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields

import numpy as np

from sim.emulators.encoding import (
    default_raw,
    identity_words,
    register_factor,
    scale_register_raw,
)
from sim.emulators.instruments import RAD_S_TO_RPM, DeviceRefusal, EmulatedInstrument
from sim.emulators.world_view import WorldView
from sim.world import WorldState
from wire.profiles import Profile, raw_words, value_encoder
from wire.rtu_frames import ILLEGAL_ADDRESS, ILLEGAL_FUNCTION

FUNCTION_SHIFT = 16  # image keys: function << 16 | address


def _derived() -> dict[str, Callable[[WorldView], float]]:
    return {
        "sensor_torque_nm": lambda w: w.sensor().torque_nm,
        "sensor_speed_rpm": lambda w: w.sensor().speed_rad_s * RAD_S_TO_RPM,
        "sensor_power_w": lambda w: w.sensor().power_w,
        "dc_power_w": lambda w: (lambda s: s.dc_bus_v * s.dc_bus_current_a)(w.snapshot()),
        "shaft_power_w": lambda w: (lambda s: s.tm_nm * s.load_omega_rad_s)(w.snapshot()),
    }


DERIVED = _derived()
STATE_SIGNALS = tuple(f.name for f in fields(WorldState) if f.type in ("float", float))
SIGNALS = (*STATE_SIGNALS, *DERIVED)
DEFAULT_SIGNALS = {"torque_nm": "sensor_torque_nm", "speed_rpm": "sensor_speed_rpm",
                   "power_w": "dc_power_w", "active_power_w": "dc_power_w",
                   "voltage_v": "dc_bus_v", "current_a": "dc_bus_current_a"}


@dataclass(frozen=True)
class Binding:
    """Where a served value comes from: a world ``signal`` (x ``scale`` + ``offset``), a
    ``constant``, or a ``raw`` word (e.g. a sentinel), with ``noise`` (standard deviation, in
    the value's unit) around a signal or constant."""

    signal: str | None = None
    constant: float | None = None
    raw: float | None = None
    scale: float = 1.0
    offset: float = 0.0
    noise: float = 0.0

    def __post_init__(self) -> None:
        if sum(x is not None for x in (self.signal, self.constant, self.raw)) != 1:
            raise ValueError("a binding is exactly one of signal, constant, raw")
        if self.signal is not None and self.signal not in SIGNALS:
            raise ValueError(f"signal {self.signal!r} is not a world signal (one of: "
                             f"{', '.join(SIGNALS)})")
        if self.noise < 0 or not math.isfinite(self.noise):
            raise ValueError(f"noise must be >= 0, got {self.noise}")


def signal_value(world: WorldView, signal: str) -> float:
    """The world signal ``signal`` now."""
    derived = DERIVED.get(signal)
    if derived is not None:
        return float(derived(world))
    return float(getattr(world.snapshot(), signal))


class ProfileEmulator(EmulatedInstrument):
    """Serves ``profile`` with each value from its ``bindings`` (or the default); ``seed``
    seeds the noise (numpy ``default_rng``)."""

    def __init__(self, profile: Profile, bindings: Mapping[str, Binding] | None = None, *,
                 seed: int = 0, name: str | None = None) -> None:
        self.profile = profile
        self.name = name or profile.name
        bindings = dict(bindings or {})
        for value in bindings:
            if value not in profile.values:
                raise ValueError(f"{value}: not a value of profile {profile.name}")
        for value in profile.values:
            if value not in bindings and value in DEFAULT_SIGNALS:
                bindings[value] = Binding(signal=DEFAULT_SIGNALS[value])
        self.bindings = bindings
        self.rng = np.random.default_rng(seed)
        self._scale_raw = {ref: scale_register_raw(profile, ref) for ref in
                           {v.scale_register for v in profile.values.values()} - {None}
                           if ref is not None}
        self._functions = {v.function for v in profile.values.values()}
        self._limits = {name: spec.raw_limits for name, spec in profile.values.items()}
        self._defaults = {name: self._scale_raw.get(name, default_raw(spec))
                          for name, spec in profile.values.items()}
        # each value as encoded: its scale times the one its scale register's served value sets
        self._served_specs = {
            name: spec if spec.scale_register is None else spec.model_copy(update={
                "scale": spec.scale * register_factor(
                    spec, self._scale_raw.get(spec.scale_register, 0.0))})
            for name, spec in profile.values.items()}
        self._encoders = {name: value_encoder(spec, profile.device.word_order)
                          for name, spec in self._served_specs.items()}
        # the unused registers a bridged read spans: a device answers them (here with 0)
        self._gaps = {(b.function << FUNCTION_SHIFT) | a: 0 for b in profile.read_blocks()
                      for a in range(b.address, b.address + b.count)}
        ident = profile.identity
        self._ident_image: dict[int, int] = {}
        if ident is not None and ident.type != "device_id":
            words = identity_words(profile)
            self._ident_image = {(ident.function << FUNCTION_SHIFT) | (ident.address + i): w
                           for i, w in enumerate(words)}
            if ident.same_as is not None:  # the same value at its mirror register
                self._ident_image[(ident.function << FUNCTION_SHIFT) | ident.same_as] = words[0]
            self._functions.add(ident.function)

    def value_now(self, world: WorldView, name: str) -> tuple[float, bool]:
        """``(value, is_raw)`` of ``name`` now: an engineering value, or a raw word."""
        binding = self.bindings.get(name)
        if binding is None:
            return self._defaults[name], True
        if binding.raw is not None:
            return binding.raw, True
        base = (binding.constant if binding.constant is not None
                else signal_value(world, str(binding.signal)) * binding.scale + binding.offset)
        if binding.noise:
            base += float(self.rng.normal(0.0, binding.noise))
        return base, False

    def image(self, world: WorldView) -> dict[int, int]:
        profile = self.profile
        order = profile.device.word_order
        image = {**self._gaps, **self._ident_image}
        for name, spec in profile.values.items():
            value, is_raw = self.value_now(world, name)
            if is_raw:
                lo, hi = self._limits[name]
                words = raw_words(spec, min(hi, max(lo, value)), order)
            else:
                words = self._encoders[name](value)
            base = spec.function << FUNCTION_SHIFT
            for i, word in enumerate(words):
                image[base | (spec.address + i)] = word
        return image

    def function_of(self, address: int) -> int | None:
        return None  # per function: see read

    def read(self, function: int, address: int, count: int, image: dict[int, int]) -> list[int]:
        if function not in self._functions:
            raise DeviceRefusal(ILLEGAL_FUNCTION)
        base = function << FUNCTION_SHIFT
        words = [image.get(base | a) for a in range(address, address + count)]
        if count < 1 or any(w is None for w in words):
            raise DeviceRefusal(ILLEGAL_ADDRESS)
        return [int(w) for w in words]  # type: ignore[arg-type]
