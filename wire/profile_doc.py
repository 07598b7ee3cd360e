"""A profile as a Markdown register table (``docs/registers.md`` is generated from the profiles).

``python -m wire.profile_doc docs/registers.md configs/devices`` rewrites every table between
``<!-- map: ROLE -->`` and ``<!-- end -->`` from the profile ``configs/devices/<emulated name>``;
a test keeps the file equal to what this prints.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from pathlib import Path

from wire.profiles import Profile, load_profile

HEADER = ("| Address | Name | Type | Scale, unit | Access | Meaning |\n"
          "|---|---|---|---|---|---|\n")
DOC_SECTIONS = {"sensor": "dyn200-emulated", "load_controller": "load-controller-emulated",
                "brake_monitor": "brake-monitor-emulated"}


def _scale(scale: float, offset: float, unit: str) -> str:
    if scale == 1.0 and offset == 0.0 and not unit:
        return ""
    cell = f"{_number(scale)} {unit}".rstrip()
    return cell + (f", offset {_number(offset)}" if offset else "")


def _number(x: float) -> str:
    """0.00001 rather than 1e-05."""
    return f"{x:.12f}".rstrip("0").rstrip(".") if 1e-9 <= abs(x) < 1e12 else f"{x:g}"


def value_table(profile: Profile) -> str:
    """Every value and identity register of ``profile``, by address."""
    rows: list[tuple[int, str]] = []
    for name, v in profile.values.items():
        access = "RW" if v.writable else "R"
        rows.append((v.address, f"| {v.address:#06x} | `{name}` | {v.type} | "
                                f"{_scale(v.scale, v.offset, v.unit)} | {access} | "
                                f"{v.description} |"))
    ident = profile.identity
    if ident is not None:
        for i in range(ident.registers):
            name, meaning = ("device_type", f"{ident.device_type:#06x}" if
                             ident.device_type is not None else "device type") if i == 0 else (
                ("firmware_version", "firmware version") if i == 1 else (f"identity_{i}", ""))
            rows.append((ident.address + i,
                         f"| {ident.address + i:#06x} | `{name}` | uint16 |  | R | {meaning} |"))
    buffer = profile.samples
    if buffer is not None:
        end = buffer.address + buffer.count - 1
        rows.append((buffer.address, f"| {buffer.address:#06x} | `samples.index` | uint32 |  | R "
                                     f"| index of the newest internal sample (1 = the first) |"))
        at = buffer.address + 2
        for name, record in buffer.values.items():
            scale = _scale(record.scale, record.offset, record.unit)
            rows.append((at, f"| {at:#06x} | `samples.{name}` | {record.type} | {scale} | R "
                             f"| newest sample; "
                             f"sample k back at + {buffer.record_width} k, up to {end:#06x} "
                             f"({buffer.depth} samples) |"))
            at += 1 if record.type.endswith("16") else 2
    body = "\n".join(row for _, row in sorted(rows))
    return HEADER + re.sub(r"0x([0-9a-f]{4})", lambda m: "0x" + m.group(1).upper(), body) + "\n"


def regenerate(doc_text: str, profile_of: Callable[[str], Profile]) -> str:
    """``doc_text`` with each marked table replaced by its profile's table."""
    for section, name in DOC_SECTIONS.items():
        start, end = f"<!-- map: {section} -->\n", "<!-- end -->"
        head, found, rest = doc_text.partition(start)
        if not found:
            raise ValueError(f"no {start.strip()} marker")
        _, found, tail = rest.partition(end)
        doc_text = head + start + value_table(profile_of(name)) + end + tail
    return doc_text


def main(argv: list[str]) -> int:
    doc, devices = Path(argv[0]), Path(argv[1])
    doc.write_text(regenerate(doc.read_text(), lambda n: load_profile(devices / f"{n}.toml")))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
