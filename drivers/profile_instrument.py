"""The generic RS485 instrument driver: any device profile read whole, as one reading.

The roster's role for an instrument without a driver of its own (``bench.instruments``) names
this class: the unit's identity is checked from its profile's ``[identity]``
(``Instrument.identify``), each reading is every value of the profile by name
(``ProfileReader.read_values``: a sentinel or a NaN is a ``BadReply``), and its transactions
are the profile's block reads (``read_plan``).
"""

from __future__ import annotations

from drivers.instrument import Instrument
from drivers.modbus_rtu import ModbusRtuClient
from drivers.profile_reader import ProfileReader
from wire.profiles import Profile
from wire.timing import TransactionSize


class ProfileInstrument(Instrument):
    """The values of ``profile`` at ``unit`` on ``client``, under ``name`` (its messages)."""

    def __init__(self, client: ModbusRtuClient, unit: int, *, profile: Profile,
                 name: str | None = None) -> None:
        super().__init__(client, unit, name or profile.name)
        self.profile = profile
        self.reader = ProfileReader(client, unit, profile)

    def read(self) -> dict[str, float]:
        """One reading: every value of the profile by name."""
        return self.reader.read_values()

    def read_plan(self) -> tuple[TransactionSize, ...]:
        """The transactions of one :meth:`read`."""
        return self.reader.read_plan()
