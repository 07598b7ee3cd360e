"""The simulated bench: the World and its emulated instruments (``sim.emulators.EmulatedBench``:
the RS485 line on a pty, the drive on a python-can ``virtual`` bus), and the real drivers on
top of both (the same code as on hardware). :func:`build_emulated_bench` builds the emulated
bench from a config, for this backend and for ``bench sim serve``.

Virtual clock: ``advance_to(tick)`` steps the emulated bench to the tick's time (drive service,
world advance, drive publish, line update), so a run is deterministic for a seed; the lines are
served in the drivers' thread (their clients' ``peer``), without a thread of their own. Real time: a
``RealTimeWorld`` thread steps it against the wall clock, and ``advance_to`` only checks it.
The ground truth is the emulated bench's kept blocks.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import can
import numpy as np

from bench.backends.base import Columns
from bench.backends.instruments import Instruments, dbc_path
from bench.backends.line_budget import sample_plan
from bench.backends.plan import BenchPlan
from bench.clocks import ClockKind
from bench.config import Config
from bench.devices import device_settings, load_device_profile, require_emulated
from bench.devices import own_lines as own_line_settings
from bench.errors import ConfigError
from bench.instruments import RS485_ROLES
from bench.recording import topics
from drivers.stats import StatsSnapshot
from sim.emulators import (
    DriveEmulator,
    EmulatedBench,
    RealTimeWorld,
    Rs485LineEmulator,
    line_instruments,
)
from sim.emulators.generic import Binding, ProfileEmulator
from sim.faults import FaultSchedule
from sim.world import World, WorldParameters
from wire.drive_frames import DriveFrames
from wire.timing import SerialTiming


def checked_dbc_path(config: Config, source: str) -> Path:
    """The config's DBC file (``can.dbc``), which must exist (ConfigError otherwise)."""
    path = dbc_path(config.can)
    if not path.is_file():
        raise ConfigError(source, "can.dbc", f"no such file: {config.can.dbc}")
    return path


def build_emulated_bench(
    config: Config,
    source: str,
    open_bus: Callable[[], can.BusABC],
    *,
    link: str | Path | None = None,
    wire_timing: bool = False,
    keep_truth: bool = False,
    plan: BenchPlan | None = None,
    faults_held: bool = False,
) -> EmulatedBench:
    """The emulated bench of ``config`` (its ``[motor]`` and physics tables, ``[rs485]``,
    ``[can]``, ``[[faults]]``), not started: the world (kernel loaded), the line (its pty opens
    on ``start``; ``link``: its path) and the drive on the bus ``open_bus`` gives, which the
    bench then owns. ``wire_timing``: pace replies even when ``rs485.wire_timing`` is off.
    ``faults_held``: the faults wait for ``bench.faults.arm`` (``sim.faults.FaultSchedule``).
    Bad config is a ``ConfigError`` naming ``source`` and the key; nothing is left open."""
    try:
        params = WorldParameters.from_config(config)
    except ValueError as exc:
        raise ConfigError(source, "[motor]", str(exc)) from None
    rs485 = config.rs485
    devices = plan.devices if plan is not None else device_settings(rs485, source)
    require_emulated(devices, source)
    try:
        units = {r.fault_device: devices[r.key].unit for r in RS485_ROLES}
        profiles = {r.fault_device: devices[r.key].profile for r in RS485_ROLES
                    if not r.emulated_layout_only}  # the others serve their emulated layout
        instruments = line_instruments(params, units, profiles)
    except ValueError as exc:
        raise ConfigError(source, "rs485.sensor.profile", str(exc)) from None
    extras, own = extra_emulators(config, source, set(instruments))
    instruments.update({unit: emulator for unit, (_, emulator, _) in extras.items()})
    dbc = checked_dbc_path(config, source)
    try:
        frames = DriveFrames(dbc, config.can.node_id)
    except Exception as exc:  # cantools' parse errors have no common base
        raise ConfigError(source, "can.dbc", f"not a usable DBC file: {exc}") from None
    world = World(params, seed=config.bench.seed if config.bench else 0)
    world.advance(0)  # compile (or load) the kernel now, not in the first step
    faults = FaultSchedule(config.faults, held=faults_held)
    timing = (SerialTiming(rs485.baudrate, turnaround_s=rs485.turnaround_s)
              if wire_timing or rs485.wire_timing else None)
    samples = plan.samples if plan is not None else sample_plan(config, source, devices)
    bus = open_bus()
    line: Rs485LineEmulator | None = None
    sample_line: Rs485LineEmulator | None = None
    own_lines: dict[str, Rs485LineEmulator] = {}
    try:
        bauds = {d.unit: d.baudrate for d in devices.values()}
        bauds.update({unit: baud for unit, (_, _, baud) in extras.items() if baud is not None})
        line = Rs485LineEmulator(world, instruments, timing=timing, faults=faults, link=link,
                                 bauds=bauds, fault_names={
                                     unit: f"instrument:{name}"
                                     for unit, (name, _, _) in extras.items()})
        if samples is not None and samples.line == "own":  # the sensor on a port of its own
            sample_timing = (SerialTiming(samples.baudrate, turnaround_s=rs485.turnaround_s)
                             if timing is not None else None)
            sample_link = None if link is None else f"{link}-samples"
            sample_line = Rs485LineEmulator(
                world, {samples.unit: instruments[samples.unit]}, timing=sample_timing,
                faults=faults, link=sample_link, bauds={samples.unit: samples.baudrate},
                fault_names={samples.unit: "sensor_samples"})
        for own_line in own_line_settings(config.instruments, rs485, source):  # its own line
            unit, emulator = own[own_line.name]
            own_lines[own_line.name] = Rs485LineEmulator(
                world, {unit: emulator},
                timing=(SerialTiming(own_line.baudrate, turnaround_s=rs485.turnaround_s)
                        if timing is not None else None),
                faults=faults, link=None if link is None else f"{link}-{own_line.name}",
                bauds={unit: own_line.baudrate},
                fault_names={unit: f"instrument:{own_line.name}"})
        drive = DriveEmulator(world, bus, frames=frames,
                              heartbeat_timeout_s=config.can.heartbeat_timeout_s, faults=faults)
    except BaseException:
        for opened in (line, sample_line, *own_lines.values()):
            if opened is not None:
                opened.stop()  # removes its temporary directory
        bus.shutdown()
        raise
    return EmulatedBench(world, line=line, drive=drive, faults=faults, keep_truth=keep_truth,
                         sample_line=sample_line, own_lines=own_lines)


def _virtual_bus(channel: str) -> can.BusABC:
    return can.Bus(interface="virtual", channel=channel, receive_own_messages=False)


class SimBackend:
    """The simulated bench of ``configs/bench/sim.toml`` (or any config with a ``[motor]``)."""

    name = "sim"

    def __init__(self, config: Config, clock: ClockKind, source: str,
                 plan: BenchPlan | None = None) -> None:
        """``plan``: the config resolved already (``bench run``), else what is needed of it is
        resolved here."""
        assert config.bench is not None
        self.clock_kind = clock
        self.tick_hz = config.bench.tick_hz
        self.realtime: RealTimeWorld | None = None
        self._world_thread: RealTimeWorld | None = None  # kept after close, for its statistics
        self._overruns_recorded = 0
        self._energy_j = [0.0, 0.0]  # DC bus, shaft: /sim/energy
        self.host_bus: can.BusABC | None = None
        # A channel of its own (python-can's virtual channels are per process, by name): benches
        # in threads of one process, or other code naming a channel alike, never hear each other.
        channel = f"{config.can.channel}-{uuid.uuid4().hex}"
        self.bench = build_emulated_bench(config, source, lambda: _virtual_bus(channel),
                                          keep_truth=True, plan=plan)
        try:
            self.host_bus = _virtual_bus(channel)
            line, sample_line = self.bench.line, self.bench.sample_line
            assert line is not None
            # Virtual clock: the lines are served in the drivers' thread, no hand-off per request.
            in_caller = clock == "virtual"
            self.bench.start(in_caller=in_caller)
            self._where = {"rs485": line.path, "can": f"virtual:{channel}"}
            if sample_line is not None:
                self._where["rs485_samples"] = sample_line.path
            for name, own_line in self.bench.own_lines.items():
                self._where[f"rs485_{name}"] = own_line.path
            world = self.bench.world
            options: dict[str, Any] = {}
            if in_caller:
                options["clock"] = lambda: world.time_s
                options["peer"] = line
                # a line without wire time has no character time: no 3.5-character silence
                options["inter_frame_gap"] = config.rs485.wire_timing
                if sample_line is not None:
                    options["samples_peer"] = sample_line
                options["extra_peers"] = dict(self.bench.own_lines)
            self.instruments = Instruments.open(
                line.path, config.rs485, self.host_bus, config.can, source=source,
                samples=plan.samples if plan is not None else sample_plan(config, source),
                devices=plan.devices if plan is not None else None,
                samples_port=sample_line.path if sample_line is not None else None,
                extras=config.instruments,
                extra_ports={name: own.path for name, own in self.bench.own_lines.items()},
                **options)
            self.instruments.identify(source)
        except BaseException:
            self.close()  # both buses and the line's pty and directory, on every failure
            raise
        i = self.instruments
        self.sensor, self.load_controller = i.sensor, i.load_controller
        self.brake_monitor, self.drive = i.brake_monitor, i.drive
        self.samples = i.samples
        self.extra_clients = i.extra_clients
        for key, driver in i.others.items():  # a role without a field: its key, as the others
            setattr(self, key, driver)

    @property
    def drive_emulator(self) -> DriveEmulator:
        """The emulated motor drive (its counters)."""
        assert self.bench.drive is not None
        return self.bench.drive

    def start(self) -> None:
        """Bench time zero. Real time: the world starts following the wall clock."""
        self.bench.take_truth()  # nothing before the run's time zero
        if self.clock_kind == "realtime":
            self.realtime = RealTimeWorld(self.bench)
            self._world_thread = self.realtime
            self.realtime.start()

    def advance_to(self, tick: int) -> None:
        """Virtual clock: the world to ``tick``'s time. Raises once an emulator thread failed
        (after advancing, so that the safe sequence can still disable the drive)."""
        if self.realtime is None:
            self.bench.step_to(tick / self.tick_hz)
        elif self.realtime.error is not None:
            raise RuntimeError(f"simulated world stopped: {self.realtime.error}")
        for line in self.bench.lines:
            if line.error is not None:
                error = line.error
                raise RuntimeError(f"RS485 line emulator stopped: {type(error).__name__}: "
                                   f"{error}")

    def take_ground_truth(self) -> Iterator[tuple[str, Columns]]:
        for block in self.bench.take_truth():
            yield topics.SIM_MOTOR, block.motor
            if block.brake["t_s"].size:
                yield topics.SIM_BRAKE, block.brake
            yield from self._energy(block.motor)
        yield from self._new_overruns()

    def _energy(self, motor: Columns) -> Iterator[tuple[str, Columns]]:
        """One ``/sim/energy`` sample per block: the energies drawn at the DC bus and given at
        the shaft since the start (the rows' powers are their steps' means: exact sums)."""
        if not motor["t_s"].size:
            return
        dt = self.bench.world.dt_s
        self._energy_j[0] += float(np.sum(motor["p_dc_w"])) * dt
        self._energy_j[1] += float(np.sum(motor["p_shaft_w"])) * dt
        yield topics.SIM_ENERGY, {"t_s": motor["t_s"][-1:], "e_dc_j": np.array([self._energy_j[0]]),
                                  "e_shaft_j": np.array([self._energy_j[1]])}

    def _new_overruns(self) -> Iterator[tuple[str, Columns]]:
        """A ``/sim/realtime`` sample when the real-time world overran since the last call."""
        stats = self.realtime_stats()
        if stats is None or stats["overruns"] == self._overruns_recorded:
            return
        self._overruns_recorded = int(stats["overruns"])
        fields = topics.SIM_REALTIME_SCHEMA.fields
        yield topics.SIM_REALTIME, {"t_s": np.array([self.bench.world.time_s]),
                                    **{key: np.array([stats[key]]) for key in fields}}

    def realtime_stats(self) -> dict[str, float] | None:
        """The real-time world's overruns (it fell more than ``max_lag_s`` behind the wall clock
        and skipped ahead): ``overruns``, ``skipped_s``, ``max_lag_s``; None on a virtual clock."""
        world = self._world_thread
        if world is None:
            return None
        return {"overruns": float(world.overruns), "skipped_s": world.skipped_s,
                "max_lag_s": world.max_lag_seen_s}

    def line_stats(self) -> dict[str, StatsSnapshot]:
        return self.instruments.line_stats()

    def describe(self) -> dict[str, str]:
        return dict(self._where)

    def close(self) -> None:
        if self.realtime is not None:
            self.realtime.stop()
            self.realtime = None
        if hasattr(self, "instruments"):
            self.instruments.close()
        self.bench.close()
        if self.host_bus is not None:
            self.host_bus.shutdown()


def extra_emulators(config: Config, source: str, taken: set[int]
                    ) -> tuple[dict[int, tuple[str, ProfileEmulator, int | None]],
                               dict[str, tuple[int, ProfileEmulator]]]:
    """``[[instruments]]`` as generic emulators: those of the shared line (unit -> (name,
    emulator, own baud rate)) and those on lines of their own (name -> (unit, emulator)); each
    value served as its ``emulate`` table says (else the generic emulator's default).
    ConfigError for a unit already taken on the shared line, an unknown value or world
    signal, a fault naming no instrument."""
    out: dict[int, tuple[str, ProfileEmulator, int | None]] = {}
    own: dict[str, tuple[int, ProfileEmulator]] = {}
    names = {spec.name for spec in config.instruments}
    # and the roster's roles the generic emulator serves (fault device "instrument:<name>")
    names |= {r.fault_device.partition(":")[2] for r in RS485_ROLES
              if r.fault_device.startswith("instrument:")}
    for index, fault in enumerate(config.faults):
        if fault.instrument is not None and fault.instrument not in names:
            raise ConfigError(source, f"faults[{index}].instrument",
                              f"{fault.instrument!r} is none of [[instruments]] "
                              f"({', '.join(sorted(names)) or 'none'})")
    for index, spec in enumerate(config.instruments):
        where = f"instruments[{index}]"
        profile = load_device_profile(spec.profile, f"{source}: {where}.profile")
        if spec.line == "shared":
            if spec.unit in taken:
                raise ConfigError(source, f"{where}.unit", f"unit {spec.unit} is already taken "
                                                           "on the line")
            taken.add(spec.unit)
        try:
            bindings = {value: Binding(signal=e.signal, constant=e.constant, raw=e.raw,
                                       scale=e.scale, offset=e.offset, noise=e.noise)
                        for value, e in spec.emulate.items()}
            emulator = ProfileEmulator(profile, bindings, seed=spec.seed,
                                       name=f"instrument:{spec.name}")
        except ValueError as exc:
            raise ConfigError(source, f"{where}.emulate", str(exc)) from None
        if spec.line == "own":
            own[spec.name] = (spec.unit, emulator)
        else:
            out[spec.unit] = (spec.name, emulator, spec.baudrate)
    return out, own
