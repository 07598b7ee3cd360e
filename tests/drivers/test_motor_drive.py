"""MotorDrive against the drive emulator on a python-can virtual bus, serving a real World."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import can
import pytest

from drivers import DriveNotResponding, MotorDrive
from sim.emulators import DriveEmulator, EmulatedBench
from sim.world import World
from wire.drive_frames import DriveFault, DriveFrames, DriveState

pytestmark = pytest.mark.timeout(30)
_channels = itertools.count()


class Rig:
    """Host driver and drive emulator on one virtual bus; ``tick`` = one 10 ms bench period."""

    def __init__(self, world: World, node_id: int = 1) -> None:
        channel = f"drive-test-{next(_channels)}"
        self.world = world
        self.host_bus = can.Bus(interface="virtual", channel=channel)
        self.drive_bus = can.Bus(interface="virtual", channel=channel)
        frames = DriveFrames(node_id=node_id)
        self.emulator = DriveEmulator(world, self.drive_bus, frames=frames,
                                      heartbeat_timeout_s=0.2)
        self.bench = EmulatedBench(world, drive=self.emulator)
        self.drive = MotorDrive(self.host_bus, node_id=node_id, status_timeout_s=0.05,
                                clock=lambda: world.time_s)

    def tick(self, enable: bool | None, speed: float = 100.0, clear: bool = False) -> None:
        if enable is not None:
            self.drive.command(enable, speed, clear_fault=clear)
        self.bench.step(self.world.steps_for(0.01))
        self.drive.poll()

    def close(self) -> None:
        self.host_bus.shutdown()
        self.drive_bus.shutdown()


@pytest.fixture
def rig(world: World) -> Iterator[Rig]:
    r = Rig(world)
    yield r
    r.close()


def test_enable_and_speed_command_run_the_motor(rig: Rig) -> None:
    for _ in range(50):
        rig.tick(True, 100.0)
    state = rig.world.snapshot()
    assert state.enabled and state.speed_reference_rad_s == 100.0
    status = rig.drive.fresh_status()
    assert status.speed_rad_s == pytest.approx(state.omega_rad_s, abs=0.005)
    assert status.speed_rad_s == pytest.approx(100.0, abs=1.0)
    assert status.torque_nm == pytest.approx(state.te_nm, abs=0.005)
    assert status.i_d_a == pytest.approx(state.i_d_a, abs=0.05)
    assert status.i_q_a == pytest.approx(state.i_q_a, abs=0.05)
    health = rig.drive.health
    assert health is not None
    assert health.dc_bus_v == pytest.approx(state.dc_bus_v, abs=0.005)
    assert health.motor_temperature_c == pytest.approx(state.motor_temperature_c, abs=0.05)
    assert (health.state, health.fault) == (DriveState.ENABLED, DriveFault.NONE)
    assert rig.drive.heartbeat_state == DriveState.ENABLED
    rig.tick(False)
    assert not rig.world.snapshot().enabled


def test_frames_come_at_their_dbc_periods_in_world_time(rig: Rig) -> None:
    for _ in range(100):  # one second of world time
        rig.tick(True, 50.0)
    stats = rig.drive.stats
    assert stats.commands_sent == 100
    assert stats.status_frames == 100  # every 10 ms
    # every 100 ms: due at 0 (sent at the first publish, t = 0.01 s), 0.1, ..., 1.0
    assert stats.health_frames == 11 and stats.heartbeats == 11
    assert rig.emulator.counts["commands"] == 100
    assert rig.drive.health is not None and rig.drive.health.counter == 10


def test_heartbeat_timeout_disables_and_latches_until_cleared(rig: Rig) -> None:
    for _ in range(20):
        rig.tick(True)
    for _ in range(19):  # 0.19 s without commands: still within the 0.2 s timeout
        rig.tick(None)
    assert rig.world.snapshot().enabled
    for _ in range(3):
        rig.tick(None)
    assert not rig.world.snapshot().enabled
    health = rig.drive.health
    rig.tick(True)  # Enable alone does not restart a latched drive
    assert not rig.world.snapshot().enabled
    for _ in range(10):
        rig.tick(True)
    health = rig.drive.health
    assert health is not None and health.fault == DriveFault.COMMAND_TIMEOUT
    assert health.state == DriveState.FAULT
    rig.tick(False, clear=True)
    rig.tick(True)
    assert rig.world.snapshot().enabled
    assert rig.emulator.fault == DriveFault.NONE


def test_no_status_frames_raise_drive_not_responding(world: World) -> None:
    bus = can.Bus(interface="virtual", channel="drive-test-silent")
    try:
        drive = MotorDrive(bus, status_timeout_s=0.05, clock=lambda: world.time_s)
        with pytest.raises(DriveNotResponding, match="no DRIVE_STATUS frame for ever"):
            drive.fresh_status()
    finally:
        bus.shutdown()


def test_node_id_offsets_every_frame(world: World) -> None:
    rig = Rig(world, node_id=3)
    try:
        rig.tick(True, 20.0)
        assert rig.drive.frames.ids["DRIVE_COMMAND"] == 0x103
        assert rig.drive.stats.status_frames == 1 and rig.world.snapshot().enabled
    finally:
        rig.close()


def test_foreign_and_garbled_frames_are_counted(rig: Rig) -> None:
    rig.drive_bus.send(can.Message(arbitration_id=0x7FF, data=b"\x00", is_extended_id=False))
    rig.drive_bus.send(can.Message(arbitration_id=0x181, data=b"\x01", is_extended_id=False))
    rig.drive.poll()
    assert rig.drive.stats.foreign_frames == 1 and rig.drive.stats.decode_errors == 1
    assert rig.drive.status is None


def test_drive_power_frames_carry_the_mean_dc_bus_over_their_period(rig: Rig) -> None:
    """Each DRIVE_POWER is the bus's mean over the 10 ms before it: the world's charge drawn
    over that time (DcBusCurrent at 0.01 A, DcBusVoltage at 0.01 V)."""
    for _ in range(30):
        rig.tick(True, 100.0)
    rig.drive.take_power()
    charges, voltages = [], []
    for _ in range(20):
        before = rig.world.snapshot().dc_charge_c
        rig.tick(True, 100.0)
        state = rig.world.snapshot()
        charges.append((state.dc_charge_c - before) / 0.01)
        voltages.append(state.dc_bus_v)
    frames = rig.drive.take_power()
    assert len(frames) == 20
    assert [f.dc_bus_current_a for f in frames] == pytest.approx(charges, abs=0.006)
    assert [f.dc_bus_v for f in frames] == pytest.approx(voltages, abs=0.006)
    assert max(charges) > 0.1  # the drive draws from the bus
    assert frames[-1].power_w == pytest.approx(frames[-1].dc_bus_v * frames[-1].dc_bus_current_a)
    assert rig.drive.power == frames[-1]
    assert rig.drive.stats.power_frames >= 20
