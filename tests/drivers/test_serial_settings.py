"""Every parity and baud-rate change on a pty: it works (the emulator answers at each), or it is
one line naming the port (a ``PortError``, exit 3 at the CLI), never a ``termios.error``
traceback. Linux ptys refuse even parity set straight from none (EINVAL) and accept it from odd:
the client goes through odd parity (``drivers.modbus_rtu.apply_parity``)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
import serial

from drivers import ModbusRtuClient, PortError
from drivers.modbus_rtu import apply_parity, apply_serial
from sim.emulators import Rs485LineEmulator
from wire.registers import DEVICE_TYPE_ADDRESS

pytestmark = pytest.mark.timeout(60)


@pytest.mark.parametrize("parity", ["N", "E", "O"])
@pytest.mark.parametrize("baudrate", [1200, 2400, 4800, 9600, 115200])
def test_a_client_opened_at_each_parity_and_baud_reads(line: Rs485LineEmulator, parity: str,
                                                       baudrate: int) -> None:
    with ModbusRtuClient(line.path, baudrate=baudrate, parity=parity, timeout_s=0.5,
                         retries=1) as client:
        assert client.read_holding_registers(2, DEVICE_TYPE_ADDRESS, 1) == (0x0202,)


def test_units_at_their_own_parity_switch_the_port_back_and_forth(
        line: Rs485LineEmulator) -> None:
    with ModbusRtuClient(line.path, baudrate=115200, parity="N", timeout_s=0.2,
                         retries=1) as client:
        client.set_unit_serial(2, 115200, "E")
        client.set_unit_serial(3, 9600, "O")
        client.set_unit_serial(1, 9600, "E", 2)
        for _ in range(3):
            assert client.read_holding_registers(2, DEVICE_TYPE_ADDRESS, 1) == (0x0202,)
            assert client.read_input_registers(3, DEVICE_TYPE_ADDRESS, 1) == (0x0203,)
            assert client.read_holding_registers(1, DEVICE_TYPE_ADDRESS, 1) == (0x0201,)


def test_baud_and_stop_bit_changes_at_even_parity_on_a_bare_pty() -> None:
    """A pty at even parity refuses some other changes (EINVAL): made through odd parity."""
    master, slave = os.openpty()
    try:
        port = serial.Serial(os.ttyname(slave), baudrate=115200, parity="N", timeout=0)
        for baudrate, stopbits, parity in ((9600, 1, "E"), (115200, 2, "E"), (1200, 1, "E"),
                                           (2400, 2, "O"), (4800, 1, "N"), (9600, 2, "E")):
            apply_serial(port, baudrate, stopbits, parity)
            assert (port.baudrate, port.stopbits, port.parity) == (baudrate, stopbits, parity)
        port.close()
    finally:
        os.close(master)
        os.close(slave)


def test_even_parity_from_none_on_a_bare_pty_is_set() -> None:
    master, slave = os.openpty()
    try:
        port = serial.Serial(os.ttyname(slave), baudrate=9600, parity="N", timeout=0)
        for parity in ("E", "N", "O", "E", "N", "E"):
            apply_parity(port, parity)
            assert port.parity == parity
        port.close()
    finally:
        os.close(master)
        os.close(slave)


def test_a_port_that_takes_no_serial_settings_is_one_line_exit_3() -> None:
    done = subprocess.run([sys.executable, "-m", "bench", "probe", "--port", os.devnull,
                           "--unit", "1", "--profile", "dyn200-emulated", "--parity", "E"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 3
    (line,) = done.stderr.splitlines()
    assert line.startswith(f"bench: error: --port: {os.devnull}: cannot open: ")
    with pytest.raises(PortError, match="cannot open"):
        ModbusRtuClient(os.devnull, parity="E").open()
