"""Encoding a profile's values as an emulator serves them: defaults for unbound values, the
scale a scale register's served value sets, identity words (shared by the sensor emulator and
the generic one)."""

from __future__ import annotations

from typing import Literal

from wire.profiles import Profile, ValueSpec, encode_value, raw_words


def default_raw(spec: ValueSpec) -> float:
    """The raw word served for a value nothing is bound to."""
    enum = spec.enum_values()
    if enum:
        return min(enum)
    lo, _ = spec.raw_limits
    return max(lo, 0.0)


def scale_register_raw(profile: Profile, register: str) -> float:
    """The raw value served for a scale register: its finest scale (the largest decimal point
    its raw range allows, up to 4; the ``scale_map`` key of the smallest scale)."""
    users = [v for v in profile.values.values() if v.scale_register == register]
    spec = profile.values[register]
    if users and users[0].scale_map:
        table = users[0].scale_map
        return float(int(min(table, key=lambda k: abs(table[k])), 0))
    _, hi = spec.raw_limits
    return float(min(hi, 4))


def register_factor(spec: ValueSpec, register_raw: float) -> float:
    if spec.scale_map is None:
        return 10.0 ** -int(register_raw)
    for text, factor in spec.scale_map.items():
        if float(int(text, 0)) == register_raw:
            return factor
    return 1.0


def identity_words(profile: Profile) -> list[int]:
    """The words of a profile's identity registers as its device would answer them."""
    ident = profile.identity
    assert ident is not None
    count = ident.registers
    if ident.type == "registers":
        return [ident.device_type or 0] + [0] * (count - 1)
    if ident.type == "string":
        text = str(ident.expected or profile.name).encode("ascii", "replace")
        text = text[:2 * count].ljust(2 * count, b"\0")
        return [(text[i] << 8) | text[i + 1] for i in range(0, 2 * count, 2)]
    number = ident.expected if isinstance(ident.expected, int) else 1
    kind: Literal["uint16", "uint32"] = "uint16" if ident.type == "uint16" else "uint32"
    return list(raw_words(ValueSpec(address=0, type=kind), number,
                          profile.device.word_order))


def encode_served(profile: Profile, name: str, value: float | None) -> tuple[int, ...]:
    """The words of ``name`` serving engineering ``value`` (None: its default raw word),
    saturating at its raw limits, with the scale its scale register's served value sets."""
    spec = profile.values[name]
    order = profile.device.word_order
    if value is None:
        if any(v.scale_register == name for v in profile.values.values()):
            return raw_words(spec, scale_register_raw(profile, name), order)
        return raw_words(spec, default_raw(spec), order)
    if spec.scale_register is not None:
        factor = register_factor(spec, scale_register_raw(profile, spec.scale_register))
        spec = spec.model_copy(update={"scale": spec.scale * factor})
    return encode_value(spec, value, order, clamp=True)
