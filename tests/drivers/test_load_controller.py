"""LoadController against the emulated load controller: every register, acting on a real World."""

from __future__ import annotations

import pytest

from drivers import ExceptionResponse, LoadController, ModbusRtuClient, TorqueSensor
from sim.emulators import Rs485LineEmulator
from sim.world import LoadMode as WorldMode
from sim.world import World
from wire.registers import AlarmCause, LoadMode, LoadStatus

pytestmark = pytest.mark.timeout(30)


def run(world: World, seconds: float) -> None:
    world.advance(world.steps_for(seconds))


def test_torque_command_becomes_shaft_torque(world: World, client: ModbusRtuClient) -> None:
    world.set_drive(True, 100.0)
    run(world, 0.3)
    controller = LoadController(client)
    controller.command(LoadMode.TORQUE, 40.0)
    state = world.snapshot()
    assert (state.load_mode, state.load_target) == (WorldMode.TORQUE, pytest.approx(40.0))
    run(world, 1.5)
    assert TorqueSensor(client).read().torque_nm == pytest.approx(40.0, abs=2.0)
    status = controller.read_status()
    assert LoadStatus.BRAKE_ON in status.status and LoadStatus.RAMP_COMPLETE in status.status
    assert LoadStatus.WATER_FLOW in status.status and not status.alarm
    world.set_cooling(flow_l_min=0.0)
    assert LoadStatus.WATER_FLOW not in controller.read_status().status
    assert status.brake_current_a == pytest.approx(world.snapshot().brake_current_a, abs=0.001)
    assert status.measured_torque_nm == pytest.approx(world.sensor().torque_nm, abs=0.01)


def test_single_register_setpoints_and_modes(world: World, client: ModbusRtuClient) -> None:
    controller = LoadController(client)
    controller.set_current(0.75)
    controller.set_mode(LoadMode.CURRENT)
    assert (world.snapshot().load_mode, world.snapshot().load_target) == (
        WorldMode.CURRENT, pytest.approx(0.75))
    controller.set_torque(-12.5)
    controller.set_mode(LoadMode.IDEAL_TORQUE)
    assert world.snapshot().load_target == pytest.approx(-12.5)
    controller.set_mode(LoadMode.FREE_RUN)
    assert world.snapshot().load_mode == WorldMode.FREE_RUN


def test_ramp_rate_reaches_the_world(world: World, client: ModbusRtuClient) -> None:
    world.set_drive(True, 100.0)
    controller = LoadController(client)
    controller.set_ramps(torque_nm_s=100.0, current_a_s=0.5)
    controller.command(LoadMode.IDEAL_TORQUE, 50.0)
    run(world, 0.1)
    assert world.snapshot().load_setpoint == pytest.approx(10.0, abs=0.1)
    assert LoadStatus.RAMP_COMPLETE not in controller.read_status().status
    run(world, 0.5)
    assert LoadStatus.RAMP_COMPLETE in controller.read_status().status


def test_every_writable_register_reads_back(client: ModbusRtuClient) -> None:
    controller = LoadController(client)
    controller.set_ramps(torque_nm_s=250.0, current_a_s=1.25)
    controller.set_pid(kp=0.004, ki=0.5, kd=0.0002)
    controller.set_alarm_limits(speed_rad_s=120.0, torque_nm=180.5, power_w=12000.0)
    controller.command(LoadMode.TORQUE, 33.33)
    s = controller.read_settings()
    assert s.mode == LoadMode.TORQUE
    assert s.torque_setpoint_nm == pytest.approx(33.33)
    assert s.current_setpoint_a == 0.0
    assert (s.torque_ramp_nm_s, s.current_ramp_a_s) == (250.0, pytest.approx(1.25))
    assert (s.pid_kp, s.pid_ki, s.pid_kd) == (
        pytest.approx(0.004), pytest.approx(0.5), pytest.approx(0.0002))
    assert s.speed_alarm_rpm == pytest.approx(120.0 * 60 / (2 * 3.141592653589793), abs=0.5)
    assert (s.torque_alarm_nm, s.power_alarm_w) == (pytest.approx(180.5), 12000.0)


def test_pid_registers_start_at_the_configured_gains(world: World, client: ModbusRtuClient) -> None:
    s = LoadController(client).read_settings()
    assert s.pid_kp == pytest.approx(world.params.brake.torque_loop_kp_a_nm)
    assert s.pid_ki == pytest.approx(world.params.brake.torque_loop_ki_a_nm_s)


def test_speed_alarm_releases_the_brake_until_cleared(
    world: World, line: Rs485LineEmulator, client: ModbusRtuClient
) -> None:
    world.set_drive(True, 100.0)
    run(world, 0.5)
    controller = LoadController(client)
    controller.command(LoadMode.CURRENT, 0.5)
    controller.set_alarm_limits(speed_rad_s=50.0)  # the motor runs at 100 rad/s
    line.update()
    status = controller.read_status()
    assert status.alarm and status.alarm_cause == AlarmCause.SPEED
    assert world.snapshot().load_mode == WorldMode.FREE_RUN
    assert controller.read_settings().mode == LoadMode.FREE_RUN
    controller.set_alarm_limits()  # all off
    controller.clear_alarm()
    line.update()
    assert controller.read_status().alarm_cause == AlarmCause.NONE


def test_torque_and_power_alarms(
    world: World, line: Rs485LineEmulator, client: ModbusRtuClient
) -> None:
    world.set_drive(True, 100.0)
    controller = LoadController(client)
    controller.command(LoadMode.IDEAL_TORQUE, 30.0)
    run(world, 0.5)
    controller.set_alarm_limits(torque_nm=20.0)
    line.update()
    assert controller.read_status().alarm_cause == AlarmCause.TORQUE
    controller.set_alarm_limits(power_w=1000.0)
    controller.clear_alarm()
    controller.command(LoadMode.IDEAL_TORQUE, 30.0)
    line.update()
    assert controller.read_status().alarm_cause == AlarmCause.POWER


def test_identify(client: ModbusRtuClient) -> None:
    assert LoadController(client).identify() == (0x0202, 0x0100)


def test_refusals_are_exception_responses(client: ModbusRtuClient) -> None:
    with pytest.raises(ExceptionResponse) as bad_value:
        client.write_register(2, 0x0000, 9)  # no mode 9
    assert bad_value.value.code == 3
    with pytest.raises(ExceptionResponse) as read_only:
        client.write_register(2, 0x0010, 1)  # status is read-only
    assert read_only.value.code == 2
    with pytest.raises(ExceptionResponse) as wrong_function:
        client.read_input_registers(2, 0x0000, 1)
    assert wrong_function.value.code == 1
    with pytest.raises(ExceptionResponse) as gap:
        client.read_holding_registers(2, 0x000A, 4)  # 0x000C..0x000F are not defined
    assert gap.value.code == 2
    assert client.stats(2).exceptions == 4 and client.stats(2).retries == 0


def test_out_of_range_setpoint_is_refused_before_the_wire(client: ModbusRtuClient) -> None:
    with pytest.raises(ValueError, match="current_setpoint"):
        LoadController(client).set_current(-1.0)
    assert client.stats(2).transactions == 0


def test_raw_mode_passes_control_bytes(client: ModbusRtuClient) -> None:
    # 0x03 is Ctrl-C and 0x0A / 0x0D are line ends in cooked mode: they must arrive unchanged.
    for raw in (0x0303, 0x0A0D, 0x1A11):
        client.write_register(2, 0x0003, raw)
        assert client.read_holding_registers(2, 0x0003, 1) == (raw,)


def test_the_host_timeout_releases_the_brake_when_the_host_falls_silent(
    world: World, line: Rs485LineEmulator, client: ModbusRtuClient
) -> None:
    """The communications watchdog (``host_timeout``): no write for longer than it while the
    brake is commanded releases it (free-run) and latches alarm 5; reads do not count as
    commands; in free-run there is nothing to release and nothing latches."""
    world.set_drive(True, 100.0)
    controller = LoadController(client)
    controller.set_host_timeout(0.05)
    assert controller.has_host_timeout()
    assert controller.read_settings().host_timeout_s == pytest.approx(0.05)
    controller.command(LoadMode.CURRENT, 0.5)
    run(world, 0.04)
    line.update()
    assert not controller.read_status().alarm  # within the timeout
    controller.set_current(0.5)  # a write: the timer starts again
    run(world, 0.04)
    line.update()
    assert not controller.read_status().alarm
    run(world, 0.02)  # 60 ms since the last write, reads in between
    line.update()
    status = controller.read_status()
    assert status.alarm and status.alarm_cause == AlarmCause.HOST_TIMEOUT
    assert world.snapshot().load_mode == WorldMode.FREE_RUN
    controller.clear_alarm()
    controller.set_mode(LoadMode.FREE_RUN)
    run(world, 0.2)
    line.update()
    assert not controller.read_status().alarm  # free-running: nothing to time out
    controller.set_host_timeout(0.0)  # off
    controller.command(LoadMode.CURRENT, 0.5)
    run(world, 0.2)
    line.update()
    assert not controller.read_status().alarm
