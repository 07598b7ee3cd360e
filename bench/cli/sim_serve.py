"""``bench sim serve``: the options, the announcement and the wait of the simulated bench served
in real time on a pty (RS485) and a CAN bus (composed by :mod:`bench.session.serve`).

Any Modbus master can then read the sensor and command the load controller from
``docs/registers.md``, and any python-can program can drive the motor from ``docs/can.md``;
the load it commands acts on the simulated motor. Serves until Ctrl-C (or SIGTERM, or
``--duration``). Faults of the config's ``[[faults]]`` apply in world time (0 at start), or,
with ``--faults-on-signal``, from each SIGUSR1 (none before the first).
"""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType
from typing import Any

import click

from bench.cli.common import emit_json, json_option, load, set_option
from bench.clocks import current_nice, raise_priority, restore_priority
from bench.config import DEFAULT_BENCH_CONFIG
from bench.config.document import display_path
from bench.devices import load_device_profile
from bench.instruments import RS485_ROLES
from bench.session.serve import open_served_bench
from sim.emulators import RealTimeWorld, Rs485LineEmulator
from sim.faults import FaultSchedule


@click.command()
@click.option("--config", "config_path", type=click.Path(path_type=Path),
              default=DEFAULT_BENCH_CONFIG, show_default="configs/bench/sim.toml",
              help="Bench config (with a [motor]).")
@click.option("--wire-timing", is_flag=True,
              help="Pace replies as the configured baud rate would (also [rs485] wire_timing).")
@click.option("--link", type=click.Path(path_type=Path), default=None,
              help="Path of the RS485 line's symlink (default: a new temporary directory).")
@click.option("--can-interface", default=None,
              help="python-can interface (default: the config's, but udp_multicast instead "
                   "of virtual, so that other processes can reach it).")
@click.option("--can-channel", default=None, help="python-can channel (udp_multicast: a group).")
@click.option("--profile", "profiles", multiple=True, metavar="ROLE=FILE",
              help="Serve an instrument by this device profile (a file or a name in "
                   "configs/devices/): ROLE sensor overrides [rs485.sensor] profile; ROLE a unit "
                   "id serves any profile there (as the [[instruments]] of the config, which it "
                   "replaces). Repeatable.")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Stop after this many seconds (default: run until Ctrl-C).")
@click.option("--faults-on-signal", is_flag=True,
              help="Hold the [[faults]] until SIGUSR1: each SIGUSR1 opens their windows again, "
                   "counted from the signal (docs/faults.md).")
@set_option
@json_option
def serve(config_path: Path, wire_timing: bool, link: Path | None, can_interface: str | None,
          can_channel: str | None, profiles: tuple[str, ...], duration: float | None,
          faults_on_signal: bool, overrides: tuple[str, ...], as_json: bool) -> None:
    """Serve the simulated bench in real time: the RS485 line (sensor, load controller, brake
    monitor) on a pty, the motor drive on CAN. Prints where, then runs until Ctrl-C."""
    loaded = load(config_path, (*overrides, *_profile_overrides(profiles)), require=("motor",))
    nice_before = current_nice()
    priority = raise_priority()  # before its threads start: they inherit it
    try:
        _serve(loaded, config_path, wire_timing, link, can_interface, can_channel, duration,
               faults_on_signal, as_json, priority)
    finally:  # an in-process caller (a test) keeps its own priority
        restore_priority(nice_before)


def _serve(loaded: Any, config_path: Path, wire_timing: bool, link: Path | None,
           can_interface: str | None, can_channel: str | None, duration: float | None,
           faults_on_signal: bool, as_json: bool, priority: str) -> None:
    served = open_served_bench(loaded, display_path(config_path), wire_timing=wire_timing,
                               link=link, can_interface=can_interface, can_channel=can_channel,
                               faults_held=faults_on_signal)
    stop = threading.Event()
    try:
        try:
            served.bench.start()
        except OSError as exc:
            raise click.BadParameter(str(exc), param_hint="--link") from None
        served.realtime.start()
        _announce(as_json, {**served.where(), "priority": priority})
        assert served.bench.line is not None
        _serve_until(stop, duration, served.realtime, served.bench.lines,
                     served.bench.faults if faults_on_signal else None)
    finally:
        served.close()
    realtime, line, drive = served.realtime, served.bench.line, served.bench.drive
    assert line is not None and drive is not None
    if realtime.error is not None:
        raise RuntimeError(f"the simulated world stopped: {realtime.error}") from realtime.error
    for served_line in served.bench.lines:  # the shared line, then the sensor's own
        if served_line.error is not None:
            which = ("RS485 line" if served_line is line else "sensor's own sample line"
                     if served_line is served.bench.sample_line else "instrument's own line")
            raise RuntimeError(f"the {which} emulator ({served_line.path}) stopped: "
                               f"{served_line.error}") from served_line.error
    if not as_json:
        click.echo(f"stopped at world time {served.bench.world.time_s:.3f} s; RS485 requests "
                   f"{line.counts['requests']}, CAN commands {drive.counts['commands']}; "
                   f"real-time overruns {realtime.overruns} ({realtime.skipped_s:.3f} s of "
                   f"world time skipped)")


def _announce(as_json: bool, where: dict[str, Any]) -> None:
    if as_json:
        emit_json(where, one_line=True)  # it keeps running: a client reads one line
    else:
        units = where["units"]
        click.echo(f"RS485: {where['rs485_path']} (-> {where['rs485_device']}), "
                   f"{where['baudrate']} baud {where['serial']}, units "
                   + " ".join(f"{r.key}={units[r.key]}" for r in RS485_ROLES)
                   + f"{', wire timing' if where['wire_timing'] else ''}")
        for key, d in where["devices"].items():
            click.echo(f"  {key}: unit {d['unit']}, profile {d['profile']}, {d['baudrate']} baud "
                       f"parity {d['parity']}")
        for name, i in where["instruments"].items():
            own = f", on its own line {i['path']} at {i['baudrate']} baud" if i["path"] else ""
            click.echo(f"  {name}: unit {i['unit']}, profile {i['profile']}{own}")
        if where["rs485_samples_path"]:
            click.echo(f"RS485 sensor samples: {where['rs485_samples_path']}, "
                       f"{where['rs485_samples_baudrate']} baud (the sensor's own port)")
        click.echo(f"CAN: {where['can_interface']} channel {where['can_channel']}, node "
                   f"{where['can_node_id']}, DBC {where['dbc']}")
        click.echo(f"Serving the simulated bench in real time {where['priority']}; Ctrl-C to "
                   "stop.")
    sys.stdout.flush()


def _profile_overrides(profiles: tuple[str, ...]) -> list[str]:
    """``--profile ROLE=FILE`` as ``rs485.ROLE.profile`` overrides, ``--profile UNIT=FILE`` as
    ``instruments`` (the files checked first)."""
    overrides, instruments = [], []
    roles = [r.key for r in RS485_ROLES]
    for text in profiles:
        role, sep, reference = text.partition("=")
        unit = int(role) if role.isdigit() else None
        if not sep or not reference or (role not in roles and not (unit and 1 <= unit <= 247)):
            raise click.BadParameter(f"{text!r}: expected ROLE=FILE with ROLE one of "
                                     f"{', '.join(roles)} or a unit id 1..247",
                                     param_hint="--profile")
        load_device_profile(reference, f"--profile {text}")
        if unit is None:
            overrides.append(f"rs485.{role}.profile={json.dumps(reference)}")
        else:
            instruments.append(f"{{name={json.dumps(f'unit{unit}')}, "
                               f"profile={json.dumps(reference)}, unit={unit}}}")
    if instruments:
        overrides.append(f"instruments=[{', '.join(instruments)}]")
    return overrides


def _serve_until(stop: threading.Event, duration: float | None, realtime: RealTimeWorld,
                 lines: tuple[Rs485LineEmulator, ...], held: FaultSchedule | None) -> None:
    """Until a signal, the duration, or any emulator stopping (the world or any line); with
    ``held`` faults, each SIGUSR1 arms them at the world's time (said on stderr)."""
    armed: list[float] = []

    def request_stop(signum: int, frame: FrameType | None) -> None:
        stop.set()

    def arm(signum: int, frame: FrameType | None) -> None:
        assert held is not None
        now = realtime.bench.world.time_s
        held.arm(now)
        armed.append(now)

    handlers = {signal.SIGINT: request_stop, signal.SIGTERM: request_stop}
    if held is not None:
        handlers[signal.SIGUSR1] = arm
    previous = {sig: signal.signal(sig, handler) for sig, handler in handlers.items()}
    try:
        deadline = None if duration is None else time.monotonic() + duration
        overruns = 0
        while not stop.is_set() and realtime.running and \
                all(line.error is None for line in lines):
            overruns = _report_overruns(realtime, overruns)
            while armed:
                click.echo(f"bench sim serve: faults armed at world time {armed.pop(0):.3f} s",
                           err=True)
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                break
            stop.wait(0.1 if remaining is None else min(0.1, remaining))
    finally:
        for sig, handler in previous.items():
            with contextlib.suppress(ValueError, TypeError):
                signal.signal(sig, handler)


def _report_overruns(realtime: RealTimeWorld, reported: int) -> int:
    """One stderr line when the world overran (fell behind the wall clock and skipped ahead)
    since ``reported``; the count now."""
    overruns = realtime.overruns
    if overruns != reported:
        click.echo(f"bench sim serve: real-time overrun ({overruns} so far, "
                   f"{realtime.skipped_s:.3f} s of world time skipped, longest lag "
                   f"{realtime.max_lag_seen_s:.3f} s): the machine was too busy", err=True)
    return overruns
