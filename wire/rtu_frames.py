"""Modbus RTU frames: build and parse requests and replies (shared by the client and emulators).

Only the functions the instruments use: 01 read coils, 02 read discrete inputs, 03 read holding
registers, 04 read input registers, 05 write single coil, 06 write single register, 16 (0x10)
write multiple registers, 43/14 (0x2B/0x0E) read device identification.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from wire.crc import crc_ok, with_crc

READ_COILS = 0x01
READ_DISCRETE = 0x02
READ_HOLDING = 0x03
READ_INPUT = 0x04
WRITE_COIL = 0x05
WRITE_REGISTER = 0x06
WRITE_REGISTERS = 0x10
MEI = 0x2B  # encapsulated interface transport
READ_DEVICE_ID = 0x0E  # its MEI type: read device identification
MAX_BIT_COUNT = 2000
SUPPORTED_FUNCTIONS = (READ_HOLDING, READ_INPUT, WRITE_COIL, WRITE_REGISTER, WRITE_REGISTERS)
COIL_ON = 0xFF00
COIL_OFF = 0x0000
MAX_READ_COUNT = 125
MAX_WRITE_COUNT = 123

ILLEGAL_FUNCTION = 1
ILLEGAL_ADDRESS = 2
ILLEGAL_VALUE = 3
DEVICE_FAILURE = 4


def read_request(unit: int, function: int, address: int, count: int) -> bytes:
    """Function 03 or 04: read ``count`` registers from ``address``."""
    return with_crc(struct.pack(">BBHH", unit, function, address, count))


def write_register_request(unit: int, address: int, value: int) -> bytes:
    """Function 06: write one 16-bit register."""
    return with_crc(struct.pack(">BBHH", unit, WRITE_REGISTER, address, value & 0xFFFF))


def write_coil_request(unit: int, address: int, on: bool) -> bytes:
    """Function 05: set one coil on (0xFF00) or off (0x0000)."""
    return with_crc(struct.pack(">BBHH", unit, WRITE_COIL, address, COIL_ON if on else COIL_OFF))


def write_registers_request(unit: int, address: int, values: tuple[int, ...]) -> bytes:
    """Function 16: write consecutive 16-bit registers."""
    head = struct.pack(">BBHHB", unit, WRITE_REGISTERS, address, len(values), 2 * len(values))
    body = struct.pack(f">{len(values)}H", *(v & 0xFFFF for v in values))
    return with_crc(head + body)


def reply_length(function: int, count: int = 0) -> int:
    """Length of the normal reply to a request (a read of ``count`` registers or bits, or a
    write)."""
    if function in (READ_HOLDING, READ_INPUT):
        return 5 + 2 * count
    if function in (READ_COILS, READ_DISCRETE):
        return 5 + (count + 7) // 8
    return 8


def bits_of_reply(reply: bytes, count: int) -> tuple[int, ...]:
    """The ``count`` bits (0/1) of a checked function 01/02 reply, least significant first."""
    data = reply[3 : 3 + reply[2]]
    return tuple((data[i // 8] >> (i % 8)) & 1 for i in range(count))


def bits_reply(unit: int, function: int, bits: list[int] | tuple[int, ...]) -> bytes:
    """The normal reply to a function 01/02 read: the bits packed eight to a byte, LSB first."""
    packed = bytearray((len(bits) + 7) // 8)
    for i, bit in enumerate(bits):
        if bit:
            packed[i // 8] |= 1 << (i % 8)
    return with_crc(struct.pack(">BBB", unit, function, len(packed)) + bytes(packed))


def device_id_request(unit: int, object_id: int) -> bytes:
    """Function 0x2B/0x0E, read code 4: one identification object (0 vendor, 1 product code,
    2 revision)."""
    return with_crc(struct.pack(">BBBBB", unit, MEI, READ_DEVICE_ID, 4, object_id))


def registers_of(reply: bytes) -> tuple[int, ...]:
    """The register values of a (checked) read reply."""
    n = reply[2] // 2
    return struct.unpack(f">{n}H", reply[3 : 3 + 2 * n])


@dataclass(frozen=True)
class Request:
    """A parsed request as a device sees it."""

    unit: int
    function: int
    address: int
    count: int  # registers to read or write; 1 for 05/06
    values: tuple[int, ...] = ()  # the written values (05: 0xFF00 or 0x0000)


def request_length(buffer: bytes | bytearray) -> int | None:
    """Length of the request frame at the start of ``buffer``; None until enough bytes are in.

    Unknown function codes give 8, the length of most requests: the device answers "illegal
    function" when the CRC still checks, and drops the bytes otherwise.
    """
    if len(buffer) < 2:
        return None
    if buffer[1] == WRITE_REGISTERS:
        if len(buffer) < 7:
            return None
        return 9 + buffer[6]
    return 8


def parse_request(frame: bytes | bytearray) -> Request | None:
    """A request frame with a good CRC as a :class:`Request`; None if the CRC is bad.

    The caller answers unsupported functions with :func:`exception_reply`.
    """
    if not crc_ok(frame):
        return None
    unit, function, address, word = struct.unpack(">BBHH", frame[:6])
    if function in (READ_COILS, READ_DISCRETE, READ_HOLDING, READ_INPUT):
        return Request(unit, function, address, word)
    if function in (WRITE_REGISTER, WRITE_COIL):
        return Request(unit, function, address, 1, (word,))
    if function == WRITE_REGISTERS:
        n_bytes = frame[6]
        values = struct.unpack(f">{n_bytes // 2}H", frame[7 : 7 + 2 * (n_bytes // 2)])
        return Request(unit, function, address, word, values)
    return Request(unit, function, address, 0)


def read_reply(unit: int, function: int, values: tuple[int, ...] | list[int]) -> bytes:
    """The normal reply to a read: unit, function, byte count, registers, CRC."""
    head = struct.pack(">BBB", unit, function, 2 * len(values))
    return with_crc(head + struct.pack(f">{len(values)}H", *[v & 0xFFFF for v in values]))


def write_reply(request: Request) -> bytes:
    """The normal reply to a write: 05/06 echo address and value; 16 echoes address and count."""
    word = request.values[0] if request.function != WRITE_REGISTERS else request.count
    return with_crc(struct.pack(">BBHH", request.unit, request.function, request.address, word))


def exception_reply(unit: int, function: int, code: int) -> bytes:
    """An exception reply: the function code with its top bit set, and the exception code."""
    return with_crc(struct.pack(">BBB", unit, (function | 0x80) & 0xFF, code))
