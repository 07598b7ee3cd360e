"""The hardware backend: the real bench on the configured serial port and CAN interface.

Always on the real-time clock. The same drivers as the simulated bench; nothing is simulated,
so there is no ground truth to record. Opening it is the pre-flight: the port opened, every
RS485 unit identified, the drive's first status and health frames received (exit 3 naming the
port, unit or channel otherwise), then no latched alarm (exit 4 naming it and `bench reset`,
or cleared and logged when ``limits.clear_alarms_at_start``).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator

import can

from bench.backends.base import Columns
from bench.backends.instruments import Instruments
from bench.backends.line_budget import sample_plan
from bench.backends.plan import BenchPlan
from bench.config import Config
from bench.errors import ConfigError
from drivers.can_bus import open_can_bus
from drivers.errors import PortError
from drivers.modbus_rtu import ModbusRtuClient
from drivers.stats import StatsSnapshot


class HardwareBackend:
    """Ports from ``[rs485]`` and ``[can]``; instruments identified before the run."""

    name = "hardware"

    def __init__(self, config: Config, source: str, *, check_alarms: bool = True,
                 plan: BenchPlan | None = None) -> None:
        rs485, can_config = config.rs485, config.can
        if not rs485.port:
            raise ConfigError(source, "rs485.port", "required on the hardware backend")
        try:
            self.bus = open_can_bus(can_config.interface, can_config.channel,
                                    bitrate=can_config.bitrate)
        except (can.CanError, OSError, ValueError, ImportError) as exc:
            raise ConfigError(source, "can.interface",
                              f"cannot open {can_config.interface} channel "
                              f"{can_config.channel!r}: {exc}") from None
        try:
            samples = plan.samples if plan is not None else sample_plan(config, source)
            self.instruments = Instruments.open(
                rs485.port, rs485, self.bus, can_config, source=source, samples=samples,
                devices=plan.devices if plan is not None else None, extras=config.instruments)
            self._open_port(source, self.instruments.client)
            if self.instruments.samples_client is not None:
                self._open_port(source, self.instruments.samples_client, "rs485.samples.port")
            for index, spec in enumerate(config.instruments):  # the lines of their own
                extra = self.instruments.extra_clients.get(spec.name)
                if extra is not None:
                    self._open_port(source, extra, f"instruments[{index}].port")
            self.instruments.identify(source)
            self.instruments.await_drive(source, can_config)
            self.cleared: list[str] = []
            if check_alarms:
                self.instruments.check_latched(config.limits.clear_alarms_at_start,
                                               self._log_clearing, f"bench reset --config {source}")
        except BaseException:
            self.close()  # the bus (and the port, if it opened) are released on every failure
            raise
        i = self.instruments
        self.sensor, self.load_controller = i.sensor, i.load_controller
        self.brake_monitor, self.drive = i.brake_monitor, i.drive
        self.samples = i.samples
        self.extra_clients = i.extra_clients
        for key, driver in i.others.items():  # a role without a field: its key, as the others
            setattr(self, key, driver)
        self._where = {"rs485": rs485.port,
                       "can": f"{can_config.interface}:{can_config.channel}"}
        if samples is not None and samples.line == "own" and samples.port:
            self._where["rs485_samples"] = samples.port
        for name, extra in i.extra_clients.items():
            self._where[f"rs485_{name}"] = extra.port

    @staticmethod
    def _open_port(source: str, client: ModbusRtuClient, key: str = "rs485.port") -> None:
        """Open a serial port before identifying anyone: a missing or unopenable port is the
        fault of ``key``, not of the first instrument asked."""
        try:
            client.open()
        except PortError as exc:
            raise ConfigError(source, key, str(exc)) from None

    def clear_latched(self, log: Callable[[str], None]) -> list[str] | None:
        """Clear the latched alarms (``bench reset``), logging each action: what is still
        latched afterwards, None when nothing was."""
        if not self.instruments.latched():
            return None
        return self.instruments.clear_latched(log)

    def _log_clearing(self, line: str) -> None:
        self.cleared.append(line)
        sys.stderr.write(f"bench: {line}\n")

    def start(self) -> None:
        """Real hardware keeps its own time."""

    def advance_to(self, tick: int) -> None:
        """Nothing to advance: the bench is real."""

    def take_ground_truth(self) -> Iterator[tuple[str, Columns]]:
        return iter(())

    def line_stats(self) -> dict[str, StatsSnapshot]:
        return self.instruments.line_stats()

    def realtime_stats(self) -> None:
        """No simulated world."""
        return None

    def describe(self) -> dict[str, str]:
        where = dict(self._where)
        if self.cleared:
            where["cleared_at_start"] = "; ".join(self.cleared)
        return where

    def close(self) -> None:
        if hasattr(self, "instruments"):
            self.instruments.close()
        self.bus.shutdown()
