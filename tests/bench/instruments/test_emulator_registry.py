"""The simulated bench follows the roster through data, not names: the emulators register
themselves by device name (``LINE_EMULATORS``), the bench line is built from that registry, the
``[[faults]]`` vocabulary is built from it and from the emulators' own fault kinds, and each
role's fault device is its emulator's name."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import pytest

from bench.config import load_config
from bench.instruments import DRIVE, RS485_ROLES
from sim.emulators import LINE_EMULATORS, DriveEmulator, line_instruments
from sim.emulators.instruments import BrakeMonitorEmulator, EmulatedInstrument
from sim.faults import DEVICES, KINDS, REPLY_FAULTS, RS485_DEVICES, FaultSpec
from sim.world import WorldParameters
from wire.registers import BRAKE_MONITOR

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def params() -> WorldParameters:
    return WorldParameters.from_config(load_config(REPO / "configs/bench/sim.toml").config)


def test_each_role_faults_on_its_emulator() -> None:
    assert [r.fault_device for r in RS485_ROLES] == list(LINE_EMULATORS)
    assert DRIVE.fault_device == DriveEmulator.name
    assert RS485_DEVICES[:len(LINE_EMULATORS)] == tuple(LINE_EMULATORS)
    assert DEVICES[-1] == DriveEmulator.name


def test_the_fault_kinds_are_the_emulators_own_and_the_rs485_ones() -> None:
    for emulator in (DriveEmulator, *LINE_EMULATORS.values()):
        for kind, (takes, needs) in emulator.own_faults.items():
            assert KINDS[kind] == ((emulator.name,), takes, needs), kind
    assert all(KINDS[kind][0] == RS485_DEVICES for kind in REPLY_FAULTS)
    with pytest.raises(ValueError, match="applies to brake_monitor, not 'sensor'"):
        FaultSpec(device="sensor", kind="brake_over_temperature", start_s=0.0)


def test_a_new_line_emulator_is_built_on_the_line_by_its_name(params: WorldParameters) -> None:
    """Giving an emulator a default unit is all it takes to be on the simulated line (its unit
    and profile given by name like the others')."""

    class Thermocouple(EmulatedInstrument):
        name = "thermocouple_test"
        register_map = BRAKE_MONITOR
        default_unit = 9
        own_faults: ClassVar[dict[str, tuple[tuple[str, ...], tuple[str, ...]]]] = {}

        @classmethod
        def for_world(cls, params: WorldParameters, profile: object = None) -> Thermocouple:
            return cls()

    try:
        assert LINE_EMULATORS["thermocouple_test"] is Thermocouple
        line = line_instruments(params, thermocouple_test_unit=12)
        assert isinstance(line[12], Thermocouple) and isinstance(line[3], BrakeMonitorEmulator)
        assert sorted(line) == [1, 2, 3, 12]
        with pytest.raises(ValueError, match="thermocouple_test need distinct unit ids"):
            line_instruments(params, {"thermocouple_test": 1})
    finally:
        del LINE_EMULATORS["thermocouple_test"]
    assert sorted(line_instruments(params)) == [1, 2, 3]


def test_an_unknown_keyword_is_refused(params: WorldParameters) -> None:
    with pytest.raises(TypeError, match="thermocouple_unit"):
        line_instruments(params, thermocouple_unit=4)
