"""A Modbus RTU slave the project did not write: pymodbus's serial server, on a pty.

Run as ``python pymodbus_slave.py LINK``: serves unit 5 (the test profile's values, and a sample
buffer at 0x0100), unit 9
(bad values: a NaN float32, a count beyond its range) and unit 11 (a brake monitor of another
layout) at 115200 baud, and makes LINK a symlink
to the pty a master opens. Two pty pairs joined back to back stand in for the cable: pymodbus
opens one end, the master the other. Prints ``ready`` once serving. The register words are
computed here with ``struct``, independently of ``wire.profiles``.
"""

from __future__ import annotations

import logging
import os
import select
import struct
import sys
import threading
import tty

from pymodbus.server import StartSerialServer
from pymodbus.simulator import DataType, SimData, SimDevice

GOOD_UNIT, BAD_UNIT, BRAKE_UNIT = 5, 9, 11
SAMPLES_ADDRESS, SAMPLES_NEWEST, SAMPLES_DEPTH = 0x0100, 1000, 60


def sample_buffer() -> list[int]:
    """A sensor's sample buffer (docs/devices.md): the uint32 index of the newest sample (high
    word first), then the newest samples first, torque and speed as int16 counts: sample ``i``
    has torque count ``4000 + i`` and speed count ``-i`` (so negative counts are exercised)."""
    words = [SAMPLES_NEWEST >> 16, SAMPLES_NEWEST & 0xFFFF]
    for row in range(SAMPLES_DEPTH):
        index = SAMPLES_NEWEST - row
        words += list(struct.unpack(">HH", struct.pack(">hh", 4000 + index, -index)))
    return words


def float_low_first(value: float) -> list[int]:
    high, low = struct.unpack(">HH", struct.pack(">f", value))
    return [low, high]


def int32_low_first(value: int) -> list[int]:
    word = value & 0xFFFFFFFF
    return [word & 0xFFFF, word >> 16]


def device(unit: int, torque: float, speed_count: int, power_raw: int, counter: int
           ) -> SimDevice:
    """Holding registers 16..20: torque float32, speed count, power int32; input registers
    100..101: the counter (one unused coil and discrete input: pymodbus wants every block)."""
    holding = [*float_low_first(torque), speed_count, *int32_low_first(power_raw)]
    regs = DataType.REGISTERS
    return SimDevice(unit, simdata=(
        [SimData(0, datatype=DataType.BITS)], [SimData(0, datatype=DataType.BITS)],
        [SimData(16, values=holding, datatype=regs),
         SimData(SAMPLES_ADDRESS, values=sample_buffer(), datatype=regs)],
        [SimData(100, values=int32_low_first(counter), datatype=regs)],
    ))


def only_own_units(sending: bool, packet: bytes) -> bytes:
    """pymodbus 3.16 answers a unit id it does not serve with exception 4 (its simulator core
    looks the id up and fails), where a device on a real bus stays silent: drop those replies."""
    if sending and packet and packet[0] not in (GOOD_UNIT, BAD_UNIT, BRAKE_UNIT):
        return b""
    return packet


def brake_monitor(unit: int) -> SimDevice:
    """A brake monitor of another layout: input registers 0x200.. with float32 coil current and
    temperature (low word first), water temperatures as int16 x 0.1, flow uint16 x 0.01, status."""
    inputs = [*float_low_first(1.25), *float_low_first(61.5), 205, 0xFFF6 & 0xFFFF, 312, 2]
    bits = DataType.BITS
    return SimDevice(unit, simdata=(
        [SimData(0, datatype=bits)], [SimData(0, datatype=bits)],
        [SimData(0, datatype=DataType.REGISTERS)],
        [SimData(0x200, values=inputs, datatype=DataType.REGISTERS)],
    ))


def bridge(a: int, b: int) -> None:
    """Copy bytes both ways between two pty masters (the cable)."""
    poller = select.poll()
    poller.register(a, select.POLLIN)
    poller.register(b, select.POLLIN)
    while True:
        for fd, _ in poller.poll():
            try:
                data = os.read(fd, 4096)
            except OSError:
                continue
            os.write(b if fd == a else a, data)


def bridged_pty(link: str) -> str:
    """Two raw pty pairs joined back to back: LINK names the master's end, the returned path is
    the server's end."""
    server_master, server_slave = os.openpty()
    client_master, client_slave = os.openpty()
    for fd in (server_slave, client_slave):
        tty.setraw(fd)
    threading.Thread(target=bridge, args=(server_master, client_master), daemon=True).start()
    os.symlink(os.ttyname(client_slave), link)
    return os.ttyname(server_slave)


def main(link: str) -> None:
    logging.disable(logging.CRITICAL)
    port = bridged_pty(link)
    devices = [device(GOOD_UNIT, 42.5, 3910, 42500, 7),
               device(BAD_UNIT, float("nan"), 9000, 0, 1), brake_monitor(BRAKE_UNIT)]
    print("ready", flush=True)
    StartSerialServer(devices, port=port, baudrate=115200,
                      ignore_missing_devices=True, trace_packet=only_own_units)


if __name__ == "__main__":
    main(sys.argv[1])
