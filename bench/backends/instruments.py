"""The real drivers of one bench, built from the configuration over given ports.

Both backends use this: the simulated bench passes its emulator's pty and a python-can
``virtual`` bus, the hardware bench the configured serial port and CAN interface. Before a run
every instrument is identified (device type register) and, on hardware, the drive's first status
and health frames awaited (``can.first_status_timeout_s``), so a wrong port, unit id or channel
is one clear error before anything moves (exit 3). A latched load-controller alarm or drive
fault then refuses the run (exit 4, naming it and how to clear it: ``bench reset``), unless
``limits.clear_alarms_at_start`` clears it (``clear_latched``, also what ``bench reset`` does).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import can

from bench.backends.line_budget import SamplePlan
from bench.config.instruments import InstrumentSpec
from bench.config.sections import CanSection, Rs485Section
from bench.devices import DeviceSetting, device_settings, own_lines
from bench.errors import ConfigError, RunAborted
from bench.instruments import RS485_ROLES, Role
from drivers.brake_monitor import BrakeMonitor
from drivers.errors import DriverError
from drivers.instrument import Instrument
from drivers.load_controller import LoadController
from drivers.modbus_rtu import ModbusRtuClient, Peer
from drivers.motor_drive import MotorDrive
from drivers.sensor_samples import SampleBufferReader
from drivers.stats import StatsSnapshot
from drivers.torque_sensor import TorqueSensor
from wire.drive_frames import DEFAULT_DBC, DriveState, drive_fault_name
from wire.registers import AlarmCause, LoadMode


def dbc_path(can_config: CanSection) -> Path:
    """The DBC file: the config's ``can.dbc`` (made absolute by ``load_config``), else the
    shipped ``configs/can/motor_drive.dbc``."""
    return Path(can_config.dbc) if can_config.dbc is not None else DEFAULT_DBC


@dataclass
class Instruments:
    """The four drivers of a bench and the line and bus under them."""

    client: ModbusRtuClient
    sensor: TorqueSensor
    load_controller: LoadController
    brake_monitor: BrakeMonitor
    drive: MotorDrive
    bus: can.BusABC
    samples: SampleBufferReader | None = None  # the sensor's high-rate buffer, when configured
    samples_client: ModbusRtuClient | None = None  # its own line ("own"), else None
    # the [[instruments]] with a line of their own ("own"): name -> the client of that line
    extra_clients: dict[str, ModbusRtuClient] = field(default_factory=dict)
    # the drivers of the roster's other RS485 roles (no field here): role key -> driver
    others: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def open(
        cls,
        port: str,
        rs485: Rs485Section,
        bus: can.BusABC,
        can_config: CanSection,
        *,
        clock: Callable[[], float] = time.monotonic,
        source: str = "[rs485]",
        samples: SamplePlan | None = None,
        samples_port: str | None = None,
        peer: Peer | None = None,
        samples_peer: Peer | None = None,
        inter_frame_gap: bool = True,
        devices: dict[str, DeviceSetting] | None = None,
        extras: tuple[InstrumentSpec, ...] = (),
        extra_ports: Mapping[str, str] | None = None,
        extra_peers: Mapping[str, Peer] | None = None,
    ) -> Instruments:
        """The drivers over ``port`` and ``bus``; with ``samples``, the sensor's sample buffer
        reader, on ``samples_port`` (default: the plan's port) when its line is its own.
        ``peer``/``samples_peer``: the lines' emulators served in the drivers' thread (the
        simulated bench on the virtual clock, ``drivers.modbus_rtu``); ``inter_frame_gap``
        False: no 3.5-character silence between frames (an emulated line without wire time).
        ``extras``: the ``[[instruments]]``; each with ``line = "own"`` gets a client on its
        port (``extra_ports[name]``, default its configured ``port``; ``extra_peers[name]``:
        its emulated line), not opened yet."""
        client = ModbusRtuClient(
            port,
            baudrate=rs485.baudrate,
            bytesize=rs485.bytesize,
            parity=rs485.parity,
            stopbits=rs485.stopbits,
            timeout_s=rs485.timeout_s,
            retries=rs485.retries,
            peer=peer,
            inter_frame_gap=inter_frame_gap,
        )
        if devices is None:
            devices = device_settings(rs485, source)
        for setting in devices.values():
            # its profile's stop bits (second edition), if it says
            client.set_unit_serial(setting.unit, setting.baudrate, setting.parity,
                                   setting.profile.device.stopbits)
        drive = MotorDrive(
            bus,
            dbc_path=dbc_path(can_config),
            node_id=can_config.node_id,
            status_timeout_s=can_config.status_timeout_s,
            clock=clock,
        )
        built = {r.key: r.driver(client, devices[r.key].unit, profile=devices[r.key].profile,
                                 name=r.key)
                 for r in RS485_ROLES}  # each role's own driver, on its unit, in its profile
        named = {f.name for f in fields(cls)}
        others = {key: driver for key, driver in built.items() if key not in named}
        built = {key: driver for key, driver in built.items() if key in named}
        reader, own = None, None
        if samples is not None:
            own = None if samples.line == "shared" else ModbusRtuClient(
                samples_port or samples.port or "", baudrate=samples.baudrate,
                bytesize=rs485.bytesize, parity=samples.parity, stopbits=rs485.stopbits,
                timeout_s=samples.timeout_s, retries=samples.retries, peer=samples_peer,
                inter_frame_gap=inter_frame_gap)
            if own is not None:
                own.name_unit(samples.unit, "sensor samples")
            reader = SampleBufferReader(own or client, samples.unit, samples.profile,
                                        samples.per_read)
        extra_clients = {}
        for line in own_lines(extras, rs485, source):
            own_client = ModbusRtuClient(
                (extra_ports or {}).get(line.name) or line.port or "", baudrate=line.baudrate,
                bytesize=rs485.bytesize, parity=line.parity, stopbits=line.stopbits,
                timeout_s=rs485.timeout_s, retries=rs485.retries,
                peer=(extra_peers or {}).get(line.name), inter_frame_gap=inter_frame_gap)
            own_client.name_unit(line.unit, line.name)
            extra_clients[line.name] = own_client
        return cls(client=client, drive=drive, bus=bus, samples=reader, samples_client=own,
                   extra_clients=extra_clients, others=others, **built)

    def identify(self, source: str) -> None:
        """Check that each unit id answers as the instrument it should be (ConfigError if not)."""
        for role, instrument in self.rs485().items():
            try:
                instrument.identify()
            except DriverError as exc:  # names the port already
                raise ConfigError(source, f"rs485.units.{role.key}", str(exc)) from None
        if self.samples is not None:
            try:
                self.samples.read()  # the buffer answers (on its own line, if it has one)
            except DriverError as exc:
                raise ConfigError(source, "rs485.samples", str(exc)) from None

    def await_drive(self, source: str, can_config: CanSection) -> None:
        """Wait for the drive's first status and health frames (ConfigError naming the CAN
        channel when they do not come within ``can.first_status_timeout_s``)."""
        drive, timeout = self.drive, can_config.first_status_timeout_s
        give_up = time.monotonic() + timeout
        while drive.status is None or drive.health is None:
            left = give_up - time.monotonic()
            if left <= 0:
                missing = "DRIVE_STATUS" if drive.status is None else "DRIVE_STATUS2 (health)"
                raise ConfigError(source, "can.channel",
                                  f"no {missing} frame from {drive.name} within {timeout:g} s "
                                  "(can.first_status_timeout_s): wrong interface, channel or "
                                  "node id, or the drive is off")
            drive.poll(min(left, 0.05))

    def latched(self) -> list[str]:
        """The latched alarms now: the load controller's alarm and the drive's fault, as lines
        naming them (empty when there is none)."""
        found = []
        status = self.load_controller.read_status()
        if status.alarm:
            cause = (status.alarm_cause.name.lower() if status.alarm_cause != AlarmCause.NONE
                     else "unspecified")
            found.append(f"{self.client.device_name(self.load_controller.unit)}: alarm "
                         f"latched ({cause})")
        self.drive.poll()
        health = self.drive.health
        if health is not None and (health.fault or health.state == DriveState.FAULT):
            code = int(health.fault) or -1
            found.append(f"{self.drive.name}: fault latched (code {code}, "
                         f"{drive_fault_name(code)})")
        return found

    def clear_latched(self, log: Callable[[str], None], timeout_s: float = 1.0) -> list[str]:
        """Clear the load controller's alarm (then free-run at 0 A) and the drive's fault (with
        the drive disabled); log each action. Returns what is still latched afterwards."""
        for line in self.latched():
            log(f"clearing: {line}")
        self.load_controller.clear_alarm()
        self.load_controller.command(LoadMode.FREE_RUN, 0.0)
        give_up = time.monotonic() + timeout_s
        while True:
            self.drive.command(False, 0.0, clear_fault=True)
            time.sleep(0.02)
            left = self.latched()
            if not left or time.monotonic() > give_up:
                break
        self.drive.command(False, 0.0)
        for line in left:
            log(f"still latched: {line}")
        return left

    def check_latched(self, clear: bool, log: Callable[[str], None], reset_hint: str) -> None:
        """Refuse to start on a latched alarm (RunAborted naming it and how to clear it), or
        clear it (``clear``: ``limits.clear_alarms_at_start``)."""
        latched = self.latched()
        if latched and clear:
            latched = self.clear_latched(log)
        if latched:
            raise RunAborted(f"refusing to start: {'; '.join(latched)}: clear it with "
                             f"`{reset_hint}` (or set limits.clear_alarms_at_start = true)")

    def rs485(self) -> dict[Role, Instrument]:
        """The RS485 instruments by role, in the roster's order."""
        return {r: self.others[r.key] if r.key in self.others else getattr(self, r.key)
                for r in RS485_ROLES}

    def line_stats(self) -> dict[str, StatsSnapshot]:
        return {i.name: i.stats for i in self.rs485().values()}

    def close(self) -> None:
        self.client.close()
        if self.samples_client is not None:
            self.samples_client.close()
        for extra in self.extra_clients.values():
            extra.close()
