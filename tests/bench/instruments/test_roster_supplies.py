"""What each slow role gives the supervisor is the role's own: its ``supply`` turns a reading
into exactly the ``Readings`` fields its ``supplies`` names, and the fields it compares with the
other instruments (``plausible``) are among them."""

from __future__ import annotations

import dataclasses

import pytest

from bench.instruments import BRAKE_MONITOR, LOAD_CONTROLLER, SLOW_ROLES, Role
from bench.run import Readings
from drivers.brake_monitor import BrakeReading
from drivers.load_controller import LoadStatusReading
from wire.registers import AlarmCause, BrakeStatus, LoadStatus

READINGS = {
    LOAD_CONTROLLER.key: LoadStatusReading(LoadStatus.ALARM, AlarmCause.TORQUE, 1.5, 42.0, 7),
    BRAKE_MONITOR.key: BrakeReading(1.4, 61.0, 20.0, 25.0, 3.5, BrakeStatus(0), 7),
}
FIELDS = {f.name for f in dataclasses.fields(Readings)}


@pytest.mark.parametrize("role", SLOW_ROLES, ids=lambda r: r.key)
def test_a_slow_role_supplies_exactly_its_declared_fields(role: Role) -> None:
    assert role.supply is not None
    values = role.supply(READINGS[role.key])
    assert tuple(values) == role.supplies
    assert set(role.supplies) <= FIELDS and set(role.plausible) <= set(role.supplies)


def test_the_values_are_the_readings() -> None:
    assert LOAD_CONTROLLER.supply is not None and BRAKE_MONITOR.supply is not None
    assert LOAD_CONTROLLER.supply(READINGS[LOAD_CONTROLLER.key]) == {
        "load_alarm": "torque", "load_estop": False, "load_torque_nm": 42.0,
        "brake_current_a": 1.5}
    assert BRAKE_MONITOR.supply(READINGS[BRAKE_MONITOR.key]) == {
        "coil_current_a": 1.4, "brake_temperature_c": 61.0, "water_flow_l_min": 3.5}
