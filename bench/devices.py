"""Device profiles for the bench: found by name in ``configs/devices/`` or by path, loaded
through ``wire.profiles``, and named per instrument in ``[rs485.sensor]`` and its siblings.

A bad profile is a :class:`~bench.errors.ConfigError` (exit 3) naming the file and key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from bench.config import CONFIG_DIR
from bench.config.instruments import InstrumentSpec
from bench.config.sections import DeviceLink, Rs485Section
from bench.errors import ConfigError
from bench.instruments import RS485_ROLES, SENSOR
from wire.emulated import emulated_profile
from wire.profiles import Profile, ProfileError, load_profile
from wire.timing import TransactionSize, read_registers_size

DEVICES_DIR = CONFIG_DIR / "devices"


def profile_path(reference: str | Path) -> Path:
    """A profile file: an existing path (absolute or from the working directory), else a name
    in ``configs/devices/`` (with or without ``.toml``)."""
    path = Path(reference)
    if path.is_file():
        return path
    name = path.name if path.suffix == ".toml" else f"{path.name}.toml"
    candidate = DEVICES_DIR / name
    return candidate if candidate.is_file() and path.parent == Path() else path


def load_device_profile(reference: str | Path, blame: str | None = None) -> Profile:
    """Load a profile; ConfigError naming the file and key (or ``blame`` for a missing file)."""
    path = profile_path(reference)
    if not path.is_file():
        where = blame or str(reference)
        raise ConfigError(where, None, f"no profile {str(reference)!r} (neither a file nor one "
                                       f"of {', '.join(known_profile_names())})")
    try:
        return load_profile(path)
    except ProfileError as exc:
        raise ConfigError(exc.source, exc.key, exc.message) from None


def known_profile_names() -> list[str]:
    return sorted(p.stem for p in DEVICES_DIR.glob("*.toml"))


def shipped_profiles() -> list[Profile]:
    """Every profile of ``configs/devices/`` (bad ones raise ConfigError)."""
    return [load_device_profile(p) for p in sorted(DEVICES_DIR.glob("*.toml"))]


@dataclass(frozen=True)
class DeviceSetting:
    """One instrument of a bench config: role key, profile, unit id, serial settings."""

    key: str  # the role's key (bench.instruments.RS485_ROLES)
    profile: Profile
    unit: int
    baudrate: int
    parity: str


def device_settings(rs485: Rs485Section, source: str) -> dict[str, DeviceSetting]:
    """The RS485 instruments of ``[rs485]`` with their profiles (the emulated ones by default);
    ConfigError if a profile is of the wrong role or two share a unit id. A role without config
    keys of its own (no ``[rs485.<key>]``, ``rs485.units.<key>``) has its roster entry's
    ``default_profile`` and ``default_unit``, on the line's settings."""
    settings: dict[str, DeviceSetting] = {}
    for entry in RS485_ROLES:
        key, role = entry.key, entry.profile_role
        assert role is not None
        link = getattr(rs485, key, None)
        if not isinstance(link, DeviceLink):  # no [rs485.<key>] of its own: its entry's
            assert entry.default_unit is not None, f"{key}: no rs485.units key, no default_unit"
            link = DeviceLink(profile=entry.default_profile, unit=entry.default_unit)
        profile = (emulated_profile(role) if link.profile is None
                   else load_device_profile(link.profile, f"{source}: rs485.{key}.profile"))
        if profile.role != role:
            raise ConfigError(source, f"rs485.{key}.profile",
                              f"{profile.name} is a {profile.role} profile, not a {role}")
        unit = link.unit if link.unit is not None else rs485.unit_of(key)
        settings[key] = DeviceSetting(key, profile, unit, link.baudrate or rs485.baudrate,
                                      link.parity or rs485.parity)
    units = [s.unit for s in settings.values()]
    if len(set(units)) != len(units):
        labels = [r.key.replace("_", " ") for r in RS485_ROLES]
        raise ConfigError(source, "rs485.units",
                          f"the {', '.join(labels[:-1])} and {labels[-1]} need distinct unit ids")
    return settings


def counterless_sensor(devices: dict[str, DeviceSetting]) -> str | None:
    """The warning for a sensor profile without a ``sample_counter`` (None when it has one):
    each answer then counts as a fresh sample, so a frozen sensor is not stale to the watchdog
    (only the plausibility checks against the other instruments can catch it)."""
    profile = devices[SENSOR.key].profile
    if "sample_counter" in profile.values:
        return None
    return (f"sensor profile {profile.name} has no sample_counter: a frozen sensor cannot be "
            f"told from a steady one (only the plausibility checks catch it)")


def require_emulated(devices: dict[str, DeviceSetting], source: str) -> None:
    """The simulated bench emulates a sensor of any layout, but the load controller and the
    brake monitor in their own layouts only: ConfigError for another."""
    for role in (r for r in RS485_ROLES if r.emulated_layout_only):
        key = role.key
        assert role.profile_role is not None
        own = emulated_profile(role.profile_role)
        if devices[key].profile.layout() != own.layout():
            raise ConfigError(source, f"rs485.{key}.profile",
                              f"{devices[key].profile.name}: the simulated bench emulates the "
                              f"{role.profile_role} of {own.name} only")


def instrument_profile(spec: InstrumentSpec, source: str, where: str) -> tuple[Profile,
                                                                             list[str]]:
    """The instrument's profile (its ``max_registers_per_read`` applied) and the values read
    (``values``, default every one); ConfigError naming the key."""
    profile = load_device_profile(spec.profile, f"{source}: {where}.profile")
    if spec.max_registers_per_read is not None:
        device = profile.device.model_copy(update={"max_registers_per_read": min(
            spec.max_registers_per_read, profile.device.max_registers_per_read)})
        profile = profile.model_copy(update={"device": device})
    names = list(spec.values) if spec.values is not None else list(profile.values)
    for name in names:
        if name not in profile.values:
            raise ConfigError(source, f"{where}.values", f"{name!r} is not a value of "
                                                         f"{profile.name}")
    return profile, names


def block_sizes(profile: Profile, names: list[str]) -> list[TransactionSize]:
    """The transactions of one reading of ``names``."""
    return [read_registers_size(b.count) if b.function > 2
            else TransactionSize(8, 5 + (b.count + 7) // 8)
            for b in profile.read_blocks(names)]


@dataclass(frozen=True)
class OwnLine:
    """The serial line of an ``[[instruments]]`` entry with ``line = "own"``: its settings
    (``port`` None until a backend gives it: the simulated bench's pty)."""

    name: str
    unit: int
    port: str | None
    baudrate: int
    parity: str
    stopbits: int


def own_lines(instruments: tuple[InstrumentSpec, ...], rs485: Rs485Section,
              source: str) -> list[OwnLine]:
    """The ``line = "own"`` instruments' lines: their baud rate, parity and stop bits (default
    the ``[rs485]`` line's; the stop bits: the profile's, if it says)."""
    out = []
    for index, spec in enumerate(instruments):
        if spec.line != "own":
            continue
        profile, _ = instrument_profile(spec, source, f"instruments[{index}]")
        out.append(OwnLine(spec.name, spec.unit, spec.port, spec.baudrate or rs485.baudrate,
                           spec.parity or rs485.parity,
                           spec.stopbits or profile.device.stopbits or rs485.stopbits))
    return out
