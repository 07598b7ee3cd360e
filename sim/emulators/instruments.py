"""The RS485 instruments as the emulator serves them: register images from a ``WorldView``.

Each instrument answers reads with words computed from the world at that moment and applies
writes to it (the load controller calls ``world.set_load``). Callers hold ``world.lock``.
Errors a real device would answer with are :class:`DeviceRefusal` (a Modbus exception code).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from sim.emulators.encoding import encode_served, identity_words
from sim.emulators.fault_schedule import FaultSchedule
from sim.emulators.world_view import WorldView
from wire.emulated import emulated_profile
from wire.profiles import SAMPLE_HEADER_WIDTH, SAMPLE_INDEX, Profile, value_encoder
from wire.registers import (
    BRAKE_MONITOR,
    DEVICE_TYPE_ADDRESS,
    FIRMWARE_VERSION,
    HEARTBEAT_MASK,
    HEARTBEAT_SHIFT,
    LOAD_CLEAR_ALARM,
    LOAD_CONTROLLER,
    LOW_FLOW_L_MIN,
    AlarmCause,
    BrakeStatus,
    LoadMode,
    LoadStatus,
    RegisterMap,
    SensorStatus,
    WordOrder,
)
from wire.rtu_frames import ILLEGAL_ADDRESS, ILLEGAL_FUNCTION, ILLEGAL_VALUE

if TYPE_CHECKING:  # the world only as a type: sim.faults builds on these classes, unloaded
    from sim.sensor import SensorReading
    from sim.world import WorldParameters

RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
BRAKE_ON_A = 0.01
RAMP_DONE_TOLERANCE = 1e-6
CONTROLLER_CYCLE_HZ = 1000.0  # the load controller's heartbeat: its control cycles
BRAKE_MONITOR_SAMPLE_HZ = 1000.0  # the brake monitor's heartbeat: its samples
# the status bits as plain ints: an image is built at every read
_LOAD_ALARM, _LOAD_ESTOP = int(LoadStatus.ALARM), int(LoadStatus.ESTOP)
_LOAD_RAMP_COMPLETE, _LOAD_BRAKE_ON = int(LoadStatus.RAMP_COMPLETE), int(LoadStatus.BRAKE_ON)
_LOAD_WATER_FLOW = int(LoadStatus.WATER_FLOW)
_BRAKE_OVER_TEMPERATURE, _BRAKE_LOW_FLOW = int(BrakeStatus.OVER_TEMPERATURE), int(
    BrakeStatus.LOW_FLOW)
_SENSOR_OVERRANGE, _SENSOR_TARED = int(SensorStatus.OVERRANGE), int(SensorStatus.TARED)


# The bench line's instruments by device name (filled by ``EmulatedInstrument`` subclasses that
# give a ``default_unit``), in the order they are defined.
LINE_EMULATORS: dict[str, type[EmulatedInstrument]] = {}


def heartbeat_bits(t_s: float, rate_hz: float) -> int:
    """Bits 8-15 of a status register: the device's cycles since power-up, mod 256."""
    return (round(t_s * rate_hz) & HEARTBEAT_MASK) << HEARTBEAT_SHIFT


class DeviceRefusal(Exception):
    """The device answers with this Modbus exception code."""

    def __init__(self, code: int) -> None:
        self.code = code
        super().__init__(code)


class EmulatedInstrument:
    """Base: the register image, reads of it, and refusals for what the map does not allow.

    A subclass that gives ``default_unit`` is one of the bench line's instruments: it is
    registered in ``LINE_EMULATORS`` under its ``name`` (the ``[[faults]]`` device it answers
    to) and built by :meth:`for_world` (``sim.emulators.line_instruments``)."""

    register_map: RegisterMap
    name: str
    default_unit: ClassVar[int | None] = None  # its unit id on the bench line (None: not on it)
    # the [[faults]] kinds only this device has: kind -> (values it takes, values it requires)
    own_faults: ClassVar[dict[str, tuple[tuple[str, ...], tuple[str, ...]]]] = {}

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__dict__.get("default_unit") is not None:
            LINE_EMULATORS[cls.name] = cls

    @classmethod
    def for_world(cls, params: WorldParameters, profile: Profile | None = None
                  ) -> EmulatedInstrument:
        """This instrument of the bench line for the world ``params`` (serving ``profile``, for
        one that serves any profile of its role)."""
        raise NotImplementedError

    def image(self, world: WorldView) -> dict[int, int]:
        """Address -> 16-bit word of every readable register, from the world now."""
        raise NotImplementedError

    def read_image(self, world: WorldView, function: int, address: int, count: int
                   ) -> dict[int, int]:
        """The image a read of ``count`` registers from ``address`` is answered from (by
        default the whole :meth:`image`; a frozen image is always the whole)."""
        return self.image(world)

    def _ident(self) -> dict[int, int]:
        return {
            DEVICE_TYPE_ADDRESS: self.register_map.device_type,
            DEVICE_TYPE_ADDRESS + 1: FIRMWARE_VERSION,
        }

    def function_of(self, address: int) -> int | None:
        """The read function that serves ``address`` (one per map by default)."""
        return self.register_map.function

    def read(self, function: int, address: int, count: int, image: dict[int, int]) -> list[int]:
        served_by = self.function_of(address)
        if served_by is not None and function != served_by:
            raise DeviceRefusal(ILLEGAL_FUNCTION)
        words = [image.get(a) for a in range(address, address + count)]
        if count < 1 or served_by is None or None in words or \
                not self._served_span(function, address, count):
            raise DeviceRefusal(ILLEGAL_ADDRESS)
        return [int(w) for w in words]  # type: ignore[arg-type]

    def _served_span(self, function: int, address: int, count: int) -> bool:
        """Whether ``function`` serves every address of the span (the map is fixed: each span
        is looked at once)."""
        spans: dict[tuple[int, int, int], bool] = self.__dict__.setdefault("_spans", {})
        key = (function, address, count)
        served = spans.get(key)
        if served is None:
            served = spans[key] = all(self.function_of(a) == function
                                      for a in range(address, address + count))
        return served

    def write(self, world: WorldView, address: int, values: tuple[int, ...]) -> None:
        raise DeviceRefusal(ILLEGAL_FUNCTION)

    def write_coil(self, world: WorldView, address: int, on: bool) -> None:
        raise DeviceRefusal(ILLEGAL_FUNCTION)

    def update(self, world: WorldView, t_s: float, faults: FaultSchedule) -> None:
        """Continuous behaviour between requests (alarm checks); nothing by default."""


def _words(register_map: RegisterMap, values: dict[str, float], order: WordOrder) -> dict[int, int]:
    image: dict[int, int] = {}
    for name, value in values.items():
        register = register_map[name]
        for offset, word in enumerate(register.encode(value, order)):
            image[register.address + offset] = word
    return image


class SensorEmulator(EmulatedInstrument):
    """A ``torque_sensor`` profile's values from ``world.sensor()`` (torque, speed, power, sample
    counter, status: whichever the profile has), encoded as it says; tare by coil 0."""

    name = "sensor"
    profile_role = "torque_sensor"
    default_unit = 1

    @classmethod
    def for_world(cls, params: WorldParameters, profile: Profile | None = None
                  ) -> SensorEmulator:
        return cls(params.sensor.sample_hz, params.sensor.range_nm, profile=profile)

    def __init__(self, sample_hz: float, range_nm: float, *, profile: Profile | None = None
                 ) -> None:
        self.profile = profile or emulated_profile(self.profile_role)
        if self.profile.role != self.profile_role:
            raise ValueError(f"profile {self.profile.name} is a {self.profile.role}, not a sensor")
        self.sample_hz = sample_hz
        self.range_nm = range_nm
        self.tare_nm = 0.0
        self._functions: dict[int, int] = {}
        for name, value in self.profile.values.items():
            for address in range(value.address, value.address + value.width):
                if self._functions.setdefault(address, value.function) != value.function:
                    raise ValueError(f"profile {self.profile.name}: {name}: the emulator serves "
                                     f"one register per address")
        self._samples_cache: tuple[tuple[int, float], dict[int, int] | None] = ((-1, 0.0), {})
        self._samples_words: list[int] = []  # the cached buffer's words, in address order
        # the image of the last reading: the sensor's values change only with a new sample
        self._image_cache: tuple[tuple[SensorReading, float] | None, dict[int, int]] = (None, {})
        self._world: WorldView | None = None
        buffer = self.profile.samples
        # the buffer's fixed layout, worked out once: (address, registers, record width) and
        # each record value's spec
        self._buffer_layout = (0, 0, 0) if buffer is None else (
            buffer.address, buffer.count, buffer.record_width)
        self._sample_specs = {} if buffer is None else buffer.value_specs()
        if buffer is not None:
            for address in range(buffer.address, buffer.address + buffer.count):
                if self._functions.setdefault(address, buffer.function) != buffer.function:
                    raise ValueError(f"profile {self.profile.name}: samples: the emulator serves "
                                     f"one register per address")
        order = self.profile.device.word_order
        # each value's encoder (one a scale register scales is encoded as served)
        self._encoders = {name: value_encoder(spec, order)
                          for name, spec in self.profile.values.items()
                          if spec.scale_register is None}
        self._index_encoder = value_encoder(SAMPLE_INDEX, order)
        self._record_encoders = {name: value_encoder(spec, order)
                                 for name, spec in self._sample_specs.items()}
        ident = self.profile.identity
        self._ident_words: dict[int, int] = {}
        if ident is not None and ident.type != "device_id":
            words = identity_words(self.profile)
            words[1:2] = [FIRMWARE_VERSION] if ident.type == "registers" and ident.registers > 1 \
                else words[1:2]
            for i in range(ident.registers):
                self._ident_words[ident.address + i] = words[i]
                self._functions[ident.address + i] = ident.function
            if ident.same_as is not None:  # the same value at its mirror register
                self._ident_words[ident.same_as] = words[0]
                self._functions[ident.same_as] = ident.function

    def function_of(self, address: int) -> int | None:
        return self._functions.get(address)

    def image(self, world: WorldView) -> dict[int, int]:
        reading = world.sensor()
        self._world = world  # the sample buffer's words are added by ``read`` when asked for
        key = (reading, self.tare_nm)
        if key == self._image_cache[0]:  # the same sample and tare: the same words
            return dict(self._image_cache[1])
        torque = reading.torque_nm - self.tare_nm
        status = 0  # SensorStatus bits, as ints
        if abs(reading.torque_nm) > self.range_nm:
            status |= _SENSOR_OVERRANGE
        if self.tare_nm != 0.0:
            status |= _SENSOR_TARED
        speed_rad_s = reading.speed_rad_s
        now = {
            "torque_nm": torque,
            "speed_rpm": speed_rad_s * RAD_S_TO_RPM,
            "speed_rad_s": speed_rad_s,
            "power_w": torque * speed_rad_s,
            "sample_counter": float(round(reading.sample_time_s * self.sample_hz) & 0xFFFFFFFF),
            "status": float(status),
        }
        encoders = self._encoders
        image = dict(self._ident_words)
        for name, spec in self.profile.values.items():
            words = (encoders[name](now[name]) if name in now and name in encoders
                     else encode_served(self.profile, name, now.get(name)))
            for offset, word in enumerate(words):
                image[spec.address + offset] = word
        self._image_cache = (key, image)
        return dict(image)

    def read_image(self, world: WorldView, function: int, address: int, count: int
                   ) -> dict[int, int]:
        """A read within the sample buffer needs none of the values' words (its own sample
        line reads nothing else): :meth:`read` adds the buffer's."""
        if self._within_buffer(function, address, count):
            self._world = world
            return {}
        return self.image(world)

    def _within_buffer(self, function: int, address: int, count: int) -> bool:
        """A read of ``count`` registers from ``address`` lies wholly in the sample buffer."""
        buffer = self.profile.samples
        first, registers, _ = self._buffer_layout
        return buffer is not None and function == buffer.function and count >= 1 \
            and first <= address and address + count <= first + registers

    def read(self, function: int, address: int, count: int, image: dict[int, int]) -> list[int]:
        buffer = self.profile.samples
        first, registers, _ = self._buffer_layout
        if buffer is not None and first not in image and \
                address < first + registers and first < address + count:
            self._sample_words(self._world)
            if image:  # a whole image (a frozen one keeps them too); read_image's is empty
                image.update(self._sample_image())
            if self._within_buffer(function, address, count):  # just made: its words as is
                return self._samples_words[address - first:address - first + count]
        return super().read(function, address, count, image)

    def _sample_image(self) -> dict[int, int]:
        """The sample buffer's registers by address, of the words :meth:`_sample_words` made
        last (built once for them, when an image is to hold them)."""
        key, image = self._samples_cache
        if image is None:
            first, registers, _ = self._buffer_layout
            image = dict(zip(range(first, first + registers), self._samples_words, strict=True))
            self._samples_cache = (key, image)
        return image

    def _sample_words(self, world: WorldView | None) -> list[int]:
        """The sample buffer's registers (header, records newest first), encoded once per new
        sample: both lines of a tick read the same words."""
        buffer = self.profile.samples
        assert buffer is not None and world is not None
        window = world.sensor_samples(buffer.depth)
        key = (window.newest_index, self.tare_nm)
        if key == self._samples_cache[0]:
            return self._samples_words

        def column(name: str) -> np.ndarray:  # only the record's columns are worked out
            if name == "torque_nm":
                return window.torque_nm - self.tare_nm
            if name == "speed_rad_s":
                return window.speed_rad_s
            if name == "speed_rpm":
                return window.speed_rad_s * RAD_S_TO_RPM
            raise KeyError(name)

        _, registers, width = self._buffer_layout
        words = np.zeros(registers, dtype=np.int64)
        words[:SAMPLE_HEADER_WIDTH] = self._index_encoder(
            float(window.newest_index & 0xFFFFFFFF))
        rows = len(window.torque_nm)
        for name, spec in self._sample_specs.items():
            values = column(name)
            start = SAMPLE_HEADER_WIDTH + spec.address
            if spec.width == 1:  # 16-bit records: vectorised (the default layout)
                lo, hi = spec.raw_limits  # clipped (np.clip's wrapper costs more than these)
                raw = np.minimum(np.maximum(np.round((values - spec.offset) / spec.scale), lo),
                                 hi)
                words[start:start + rows * width:width] = raw.astype(np.int64) & 0xFFFF
                continue
            encode = self._record_encoders[name]
            for row in range(rows):
                at = start + row * width
                words[at:at + spec.width] = encode(float(values[row]))
        self._samples_words = words.tolist()
        self._samples_cache = (key, None)  # its image by address: when asked (_sample_image)
        return self._samples_words

    def write_coil(self, world: WorldView, address: int, on: bool) -> None:
        if address != 0:
            raise DeviceRefusal(ILLEGAL_ADDRESS)
        self.tare_nm = world.sensor().torque_nm if on else 0.0


class LoadControllerEmulator(EmulatedInstrument):
    """Holds the writable registers; mode, setpoints and ramps go to ``world.set_load``.

    An alarm (speed, torque or power above its non-zero limit, or the e-stop) releases the
    brake: mode becomes free-run and the alarm latches until ``command`` = 1 is written. So does
    its communications watchdog: ``host_timeout`` ms (non-zero) of world time without a write
    while a non-zero setpoint is applied (``AlarmCause.HOST_TIMEOUT``): a frozen host leaves no
    brake applied.
    """

    name = "load_controller"
    register_map = LOAD_CONTROLLER
    default_unit = 2
    own_faults: ClassVar[dict[str, tuple[tuple[str, ...], tuple[str, ...]]]] = {
        "estop": ((), ())}  # the e-stop input active: brake released, alarm latched

    @classmethod
    def for_world(cls, params: WorldParameters, profile: Profile | None = None
                  ) -> LoadControllerEmulator:
        brake = params.brake
        return cls(pid_kp=brake.torque_loop_kp_a_nm, pid_ki=brake.torque_loop_ki_a_nm_s)

    def __init__(self, pid_kp: float = 0.0, pid_ki: float = 0.0, pid_kd: float = 0.0) -> None:
        m = self.register_map
        self.values: dict[str, int] = {r.name: 0 for r in m.registers if r.writable}
        for name, gain in (("pid_kp", pid_kp), ("pid_ki", pid_ki), ("pid_kd", pid_kd)):
            self.values[name] = m[name].to_raw(gain)
        self.alarm = AlarmCause.NONE
        self.last_write_s: float | None = None  # world time of the host's last write
        self._limits_cache: tuple[tuple[int, ...], tuple[float, bool, float, float, float]] \
            | None = None  # the registers' values, what _limits made of them

    def _setpoint(self) -> tuple[LoadMode, float, float | None]:
        m, v = self.register_map, self.values
        mode = LoadMode(v["mode"])
        if mode == LoadMode.CURRENT:
            setpoint = m["current_setpoint"].from_raw(v["current_setpoint"])
            ramp = m["current_ramp"].from_raw(v["current_ramp"])
        elif mode in (LoadMode.TORQUE, LoadMode.IDEAL_TORQUE):
            raw = v["torque_setpoint"]
            setpoint = m["torque_setpoint"].from_raw(raw - 0x10000 if raw >= 0x8000 else raw)
            ramp = m["torque_ramp"].from_raw(v["torque_ramp"])
        else:
            setpoint, ramp = 0.0, 0.0
        return mode, setpoint, (ramp or None)

    def _apply(self, world: WorldView) -> None:
        mode, setpoint, ramp = self._setpoint()
        world.set_load(mode, setpoint, ramp)

    def write(self, world: WorldView, address: int, values: tuple[int, ...]) -> None:
        at = self.register_map.by_address
        registers = [at.get(address + i) for i in range(len(values))]
        if any(r is None or not r.writable for r in registers):
            raise DeviceRefusal(ILLEGAL_ADDRESS)
        for register, value in zip(registers, values, strict=True):
            assert register is not None
            if register.name == "mode" and value not in LoadMode._value2member_map_:
                raise DeviceRefusal(ILLEGAL_VALUE)
            if register.name == "command" and value not in (0, LOAD_CLEAR_ALARM):
                raise DeviceRefusal(ILLEGAL_VALUE)
        self.last_write_s = world.time_s
        for register, value in zip(registers, values, strict=True):
            assert register is not None
            if register.name == "command":
                if value == LOAD_CLEAR_ALARM:
                    self.alarm = AlarmCause.NONE
                continue
            self.values[register.name] = value
        if self.alarm != AlarmCause.NONE:
            self.values["mode"] = int(LoadMode.FREE_RUN)
        self._apply(world)

    def update(self, world: WorldView, t_s: float, faults: FaultSchedule) -> None:
        if self.alarm != AlarmCause.NONE:
            return
        cause = self._alarm_cause(world, t_s, faults)
        if cause != AlarmCause.NONE:
            self.alarm = cause
            self.values["mode"] = int(LoadMode.FREE_RUN)
            self._apply(world)

    def _alarm_cause(self, world: WorldView, t_s: float, faults: FaultSchedule) -> AlarmCause:
        if faults.active(self.name, "estop", t_s) is not None:
            return AlarmCause.ESTOP
        timeout_s, setpoint_on, speed_limit, torque_limit, power_limit = self._limits()
        if timeout_s > 0 and setpoint_on and self.last_write_s is not None \
                and t_s - self.last_write_s > timeout_s:
            return AlarmCause.HOST_TIMEOUT
        reading = world.sensor()
        speed_rpm = abs(reading.speed_rad_s) * RAD_S_TO_RPM
        torque = abs(reading.torque_nm)
        power = abs(reading.torque_nm * reading.speed_rad_s)
        checks = (
            (AlarmCause.SPEED, speed_rpm, speed_limit),
            (AlarmCause.TORQUE, torque, torque_limit),
            (AlarmCause.POWER, power, power_limit),
        )
        for cause, value, limit in checks:
            if limit > 0 and value > limit:
                return cause
        return AlarmCause.NONE

    def _limits(self) -> tuple[float, bool, float, float, float]:
        """(host timeout in s, a non-zero setpoint applied, the speed, torque and power alarm
        limits) from the registers now; worked out again only when they change (the alarm
        check runs at every step and request, the registers change with a write)."""
        key = tuple(self.values.values())
        cached = self._limits_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        m, v = self.register_map, self.values
        limits = (m["host_timeout"].from_raw(v["host_timeout"]) / 1000.0,
                  self._setpoint()[1] != 0,
                  m["speed_alarm"].from_raw(v["speed_alarm"]),
                  m["torque_alarm"].from_raw(v["torque_alarm"]),
                  m["power_alarm"].from_raw(v["power_alarm"]))
        self._limits_cache = (key, limits)
        return limits

    def image(self, world: WorldView) -> dict[int, int]:
        m = self.register_map
        image = {m[name].address: value for name, value in self.values.items()}
        image[m["command"].address] = 0
        state = world.snapshot()
        status = 0  # LoadStatus bits, as ints (IntFlag arithmetic costs at every read)
        if self.alarm != AlarmCause.NONE:
            status |= _LOAD_ALARM
        if self.alarm == AlarmCause.ESTOP:
            status |= _LOAD_ESTOP
        if abs(state.load_setpoint - state.load_target) <= RAMP_DONE_TOLERANCE:
            status |= _LOAD_RAMP_COMPLETE
        if state.brake_current_a > BRAKE_ON_A:
            status |= _LOAD_BRAKE_ON
        if state.water_flow_l_min >= LOW_FLOW_L_MIN:
            status |= _LOAD_WATER_FLOW
        image[m["status"].address] = status | heartbeat_bits(world.time_s, CONTROLLER_CYCLE_HZ)
        image[m["alarm_cause"].address] = int(self.alarm)
        image[m["brake_current"].address] = m["brake_current"].encode(state.brake_current_a)[0]
        torque = world.sensor().torque_nm
        image[m["measured_torque"].address] = m["measured_torque"].encode(torque)[0]
        image.update(self._ident())
        return image


class BrakeMonitorEmulator(EmulatedInstrument):
    """Coil current and temperature, cooling water temperatures and flow (input registers)."""

    name = "brake_monitor"
    register_map = BRAKE_MONITOR
    default_unit = 3
    own_faults: ClassVar[dict[str, tuple[tuple[str, ...], tuple[str, ...]]]] = {
        "brake_over_temperature": (("temperature_c",), ())}  # the coil reads that hot

    @classmethod
    def for_world(cls, params: WorldParameters, profile: Profile | None = None
                  ) -> BrakeMonitorEmulator:
        return cls(params.brake.max_temperature_c)

    def __init__(self, max_temperature_c: float) -> None:
        self.max_temperature_c = max_temperature_c
        self.forced_temperature_c: float | None = None

    def update(self, world: WorldView, t_s: float, faults: FaultSchedule) -> None:
        fault = faults.active(self.name, "brake_over_temperature", t_s)
        if fault is None:
            self.forced_temperature_c = None
        else:
            value = fault.temperature_c
            self.forced_temperature_c = 150.0 if value is None else value

    def image(self, world: WorldView) -> dict[int, int]:
        s = world.snapshot()
        forced = self.forced_temperature_c
        coil = s.brake_temperature_c if forced is None else forced
        status = 0  # BrakeStatus bits, as ints
        if coil > self.max_temperature_c:
            status |= _BRAKE_OVER_TEMPERATURE
        if s.water_flow_l_min < LOW_FLOW_L_MIN:
            status |= _BRAKE_LOW_FLOW
        image = _words(self.register_map, {
            "coil_current": s.brake_current_a,
            "coil_temperature": coil,
            "water_inlet_temperature": s.water_in_c,
            "water_outlet_temperature": s.water_out_c,
            "water_flow": s.water_flow_l_min,
            "status": status | heartbeat_bits(world.time_s, BRAKE_MONITOR_SAMPLE_HZ),
        }, "high_first")
        image.update(self._ident())
        return image


__all__ = [
    "BrakeMonitorEmulator",
    "DeviceRefusal",
    "EmulatedInstrument",
    "LoadControllerEmulator",
    "SensorEmulator",
]
