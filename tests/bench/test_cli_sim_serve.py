"""``bench sim serve`` in a subprocess, driven by independent tools: minimalmodbus on the RS485
pty (from docs/registers.md alone) and python-can + cantools on udp_multicast (docs/can.md).
A torque setpoint written by minimalmodbus shows up as shaft torque."""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import can
import cantools
import minimalmodbus
import pytest

from drivers.can_bus import open_can_bus

pytestmark = pytest.mark.timeout(90)
REPO = Path(__file__).resolve().parents[2]
DBC = REPO / "configs" / "can" / "motor_drive.dbc"


class Served:
    def __init__(self, process: subprocess.Popen[str], where: dict) -> None:  # type: ignore[type-arg]
        self.process = process
        self.where = where


@pytest.fixture
def served(tmp_path: Path, multicast_group: Callable[..., str]) -> Iterator[Served]:
    group = multicast_group()
    command = [sys.executable, "-m", "bench", "sim", "serve", "--json",
               "--link", str(tmp_path / "rs485"), "--can-channel", group,
               # this VM pauses processes for up to ~250 ms: the test is about the wire, so the
               # drive's 0.2 s command timeout (a latched fault) must not trip on a host stall
               "--set", "can.heartbeat_timeout_s=2.0"]
    process = subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        line = process.stdout.readline()  # type: ignore[union-attr]  # --json: one line
        if not line:
            pytest.fail(f"bench sim serve exited: {process.stderr.read()}")  # type: ignore[union-attr]
        yield Served(process, json.loads(line))
    finally:
        if process.poll() is None:
            process.kill()
        process.wait(timeout=10)


class DriveCommander:
    """Sends DRIVE_COMMAND every 20 ms from its own thread, encoded by cantools from the DBC."""

    def __init__(self, channel: str, speed_rad_s: float) -> None:
        self.db = cantools.database.load_file(str(DBC))
        self.bus = open_can_bus("udp_multicast", channel)
        self.speed = speed_rad_s
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        message = self.db.get_message_by_name("DRIVE_COMMAND")
        counter = 0
        while not self.stop.wait(0.02):
            data = message.encode({"Enable": 1, "ClearFault": 0, "Counter": counter,
                                   "SpeedCommand": self.speed})
            self.bus.send(can.Message(arbitration_id=message.frame_id, data=data,
                                      is_extended_id=False))
            counter = (counter + 1) % 16

    def latest_speed(self, timeout_s: float = 2.0) -> float:
        """Speed of the newest DRIVE_STATUS (older frames waiting in the socket are skipped)."""
        status = self.db.get_message_by_name("DRIVE_STATUS")
        newest = None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            frame = self.bus.recv(timeout=0.0 if newest is not None else 0.1)
            if frame is None and newest is not None:
                return float(status.decode(newest.data)["Speed"])
            if frame is not None and frame.arbitration_id == status.frame_id:
                newest = frame
        raise AssertionError("no DRIVE_STATUS from bench sim serve")

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=2)
        self.bus.shutdown()


def _instrument(port: str, unit: int) -> minimalmodbus.Instrument:
    instrument = minimalmodbus.Instrument(port, unit)
    instrument.serial.baudrate = 115200
    instrument.serial.timeout = 0.5
    return instrument


def _one_reading(sensor: minimalmodbus.Instrument) -> tuple[float, float, float]:
    """Torque (Nm), speed (rpm) and power (W) from one read of registers 0x0000-0x0005 (three
    signed 32-bit values, high word first, docs/registers.md): the sensor's values of one instant.
    Read one by one, they belong to moments apart, and a bench still settling (or a host that
    paused the reader) makes power and torque x speed disagree."""
    words = sensor.read_registers(0x0000, 6)
    values = struct.unpack(">iii", struct.pack(">6H", *words))
    return values[0] * 0.01, values[1] * 0.1, values[2] * 0.1


def test_an_independent_master_commands_torque_that_reaches_the_shaft(served: Served) -> None:
    where = served.where
    port = where["rs485_path"]
    assert Path(port).is_symlink() and where["units"] == {
        "sensor": 1, "load_controller": 2, "brake_monitor": 3}
    assert where["priority"].startswith("at nice"), where["priority"]  # bench.clocks
    sensor, controller, monitor = (_instrument(port, u) for u in (1, 2, 3))
    drive = DriveCommander(where["can_channel"], speed_rad_s=100.0)
    try:
        assert sensor.read_register(0x00F0) == 0x0201
        assert controller.read_register(0x00F0) == 0x0202
        assert monitor.read_register(0x00F0, functioncode=4) == 0x0203
        time.sleep(1.0)  # the drive runs the motor up to 100 rad/s
        assert drive.latest_speed() == pytest.approx(100.0, abs=3.0)
        rpm = sensor.read_long(0x0002, signed=True) * 0.1
        assert rpm == pytest.approx(100.0 * 60 / (2 * 3.14159265), rel=0.03)
        idle_torque = sensor.read_long(0x0000, signed=True) * 0.01
        assert idle_torque < 10.0

        controller.write_register(0x0001, 30.0, number_of_decimals=2, signed=True)
        controller.write_register(0x0000, 2)  # closed-loop torque mode
        assert controller.read_register(0x0001, number_of_decimals=2, signed=True) == 30.0
        time.sleep(2.0)
        torque, loaded_rpm, power = _one_reading(sensor)  # one block read: one instant
        assert torque == pytest.approx(30.0, abs=3.0)
        assert power == pytest.approx(torque * loaded_rpm * 2 * 3.14159265 / 60, rel=0.01)
        status = controller.read_register(0x0010)
        assert status & 0b0100  # brake on
        assert monitor.read_register(0x0000, number_of_decimals=3, functioncode=4) > 0.05
        counts = [sensor.read_long(0x0006) for _ in range(2)]
        assert counts[1] >= counts[0]  # the sample counter runs in real time

        controller.write_register(0x0000, 0)  # free-run: the load goes away
        time.sleep(1.0)
        assert sensor.read_long(0x0000, signed=True) * 0.01 < 10.0
    finally:
        drive.close()
        sensor.serial.close()
    served.process.send_signal(signal.SIGINT)
    _, err = served.process.communicate(timeout=15)
    assert served.process.returncode == 0, err
    assert not Path(port).exists()  # the pty pair and its link are gone


def test_an_overrun_of_the_served_world_is_reported(served: Served) -> None:
    """The process is stopped (SIGSTOP) for longer than the world may lag: on waking, the world
    skips ahead, counts the overrun, and ``bench sim serve`` says so on stderr."""
    process = served.process
    process.send_signal(signal.SIGSTOP)
    time.sleep(0.6)
    process.send_signal(signal.SIGCONT)
    time.sleep(0.5)  # a few of its 0.1 s polls
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=15)
    assert process.returncode == 0, err
    reports = [line for line in err.splitlines() if "real-time overrun" in line]
    assert reports and reports[0].startswith("bench sim serve: real-time overrun ("), err
    skipped = float(reports[-1].split("so far, ")[1].split(" s of world time skipped")[0])
    assert skipped >= 0.25, reports  # more than the world's max_lag_s (0.25 s) was given up


def test_bad_inputs_exit_with_one_line(run_cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    missing = run_cli("sim", "serve", "--config", str(tmp_path / "nope.toml"), "--duration", "1")
    assert missing.exit_code == 3 and "nope.toml" in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1
    keep = tmp_path / "precious"
    keep.write_text("not a pty")
    clash = run_cli("sim", "serve", "--link", str(keep), "--duration", "1")
    assert clash.exit_code == 2 and "not a symlink" in clash.stderr
    assert keep.read_text() == "not a pty"
    bad_dbc = run_cli("sim", "serve", "--set", "can.dbc=missing.dbc", "--duration", "1")
    assert bad_dbc.exit_code == 3 and "can.dbc" in bad_dbc.stderr


def test_a_bad_can_channel_option_is_named_in_one_line() -> None:
    """In a real process, so python-can's end-of-life log of a half-built bus would show."""
    result = subprocess.run(
        [sys.executable, "-m", "bench", "sim", "serve", "--can-channel", "notanip",
         "--duration", "1"], cwd=REPO, capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 3
    assert result.stderr.splitlines() == [
        "bench: error: --can-channel: cannot open udp_multicast channel: 'notanip' is not an "
        "IP multicast group address (e.g. 239.74.163.2)"
    ]


def test_a_bad_configured_channel_names_the_config_key(run_cli) -> None:  # type: ignore[no-untyped-def]
    result = run_cli("sim", "serve", "--set", "can.interface=udp_multicast",
                     "--set", "can.channel=10.0.0.1", "--duration", "1")
    assert result.exit_code == 3
    assert result.stderr.startswith("bench: error: configs/bench/sim.toml: can.channel: ")
    assert "'10.0.0.1' is not an IP multicast group address" in result.stderr


class _HalfBuiltBus(can.BusABC):
    """Fails after BusABC.__init__, as UdpMulticastBus does when its socket cannot be set up."""

    def __init__(self) -> None:
        super().__init__(channel="x")
        raise OSError("could not create or configure socket")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise NotImplementedError

    def _recv_internal(self, timeout: float | None) -> tuple[None, bool]:
        return None, False


def test_a_bus_failing_in_its_constructor_leaves_no_shutdown_log(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    import gc

    from bench.errors import ConfigError
    from bench.session import serve as sim_serve

    monkeypatch.setattr(sim_serve, "open_can_bus", lambda interface, channel: _HalfBuiltBus())
    with pytest.raises(ConfigError) as raised:
        sim_serve._can_bus("udp_multicast", "239.74.163.9", ("--can-channel", None),
                           ("--can-channel", None))
    assert str(raised.value) == ("--can-channel: cannot open udp_multicast channel "
                                 "'239.74.163.9': could not create or configure socket")
    del raised
    gc.collect()
    assert not [r for r in caplog.records if "not properly shut down" in r.getMessage()]


def test_serve_stops_when_the_sensor_sample_line_dies(tmp_path: Path, monkeypatch,  # type: ignore[no-untyped-def]
                                                      multicast_group: Callable[..., str]) -> None:
    """The served bench has two RS485 lines (the shared one and the sensor's own sample port):
    the sample line's thread failing stops the command at once, naming that line, instead of
    serving on with one port dead (it used to watch the shared line only)."""
    from bench.cli import main
    from sim.emulators import Rs485LineEmulator

    real_loop = Rs485LineEmulator._serve_loop

    def loop_then_die(self: Rs485LineEmulator) -> None:
        if self.path is not None and self.path.endswith("-samples"):
            time.sleep(0.3)
            raise OSError("pty gone")
        real_loop(self)

    monkeypatch.setattr(Rs485LineEmulator, "_serve_loop", loop_then_die)
    started = time.monotonic()
    with pytest.raises(RuntimeError, match=r"the sensor's own sample line emulator "
                                           r"\(.*rs485-samples\) stopped: pty gone"):
        main(["sim", "serve", "--duration", "30", "--link", str(tmp_path / "rs485"),
              "--can-channel", multicast_group()])
    assert time.monotonic() - started < 15.0
