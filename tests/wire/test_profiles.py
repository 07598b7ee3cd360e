"""Device profiles: the shipped files, validation errors naming the key, block reads, decoding;
docs/registers.md generated from the emulated profiles, which equal wire/registers.py."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest

from wire.emulated import EMULATED_NAMES, emulated_profile
from wire.profile_doc import regenerate
from wire.profiles import (
    SAMPLE_INDEX,
    BadValue,
    ProfileError,
    compile_block,
    encode_value,
    load_profile,
    parse_profile,
    value_encoder,
)

ROOT = Path(__file__).resolve().parents[2]
DEVICES = ROOT / "configs" / "devices"
DOC = ROOT / "docs" / "registers.md"


def _sensor(**values: dict) -> dict:
    return {"device": {"name": "t", "role": "torque_sensor"},
            "values": {"torque_nm": {"address": 0, "type": "int32", "scale": 0.01},
                       "speed_rpm": {"address": 2, "type": "int16"}, **values}}


def test_every_shipped_profile_loads_and_says_where_its_layout_comes_from() -> None:
    files = sorted(DEVICES.glob("*.toml"))
    assert len(files) >= 5
    for path in files:
        profile = load_profile(path)
        assert profile.name == path.stem
        assert profile.device.source and profile.device.description


@pytest.mark.parametrize("role", sorted(EMULATED_NAMES))
def test_the_emulated_profiles_are_the_emulators_maps(role: str) -> None:
    """Two statements of one layout (the file, the code the emulator serves) must agree."""
    from_file = load_profile(DEVICES / f"{EMULATED_NAMES[role]}.toml")
    assert from_file.layout() == emulated_profile(role).layout()
    stated = {name: v.accuracy for name, v in from_file.values.items()}
    assert stated == {name: v.accuracy for name, v in emulated_profile(role).values.items()}


def test_docs_registers_md_is_generated_from_the_emulated_profiles() -> None:
    regenerated = regenerate(DOC.read_text(), lambda n: load_profile(DEVICES / f"{n}.toml"))
    assert DOC.read_text() == regenerated, (
        "out of date: python -m wire.profile_doc docs/registers.md configs/devices")


@pytest.mark.parametrize(("change", "key", "message"), [
    ({"values": {"torque_nm": {"address": 0, "type": "int32", "colour": 1},
                 "speed_rpm": {"address": 2, "type": "int16"}}},
     "values.torque_nm.colour", "unknown key"),
    ({"values": {"torque_nm": {"address": "0", "type": "int32"},
                 "speed_rpm": {"address": 2, "type": "int16"}}},
     "values.torque_nm.address", "valid integer"),
    ({"values": {"torque_nm": {"address": 0, "type": "int128"},
                 "speed_rpm": {"address": 2, "type": "int16"}}},
     "values.torque_nm.type", "must be one of"),
    ({"values": {"torque_nm": {"address": 0, "type": "int32"},
                 "speed_rpm": {"address": 1, "type": "int16"}}},
     "values.speed_rpm", "register 0x0001 (function 3) is also values.torque_nm"),
    ({"values": {"speed_rpm": {"address": 2, "type": "int16"}}},
     "values.torque_nm", "required for a torque_sensor, missing"),
    ({"values": {"torque_nm": {"address": 0, "type": "uint16", "raw_max": 70000},
                 "speed_rpm": {"address": 2, "type": "int16"}}},
     "values.torque_nm", "raw_max = 70000 is outside the uint16 range [0, 65535]"),
    ({"values": {"torque_nm": {"address": 0xFFFF, "type": "float32"},
                 "speed_rpm": {"address": 2, "type": "int16"}}},
     "values.torque_nm", "runs past register 0xFFFF"),
    ({"values": {"torque_nm": {"address": 0, "type": "int32"},
                 "speed_rpm": {"address": 2, "type": "int16"},
                 "speed_rad_s": {"address": 3, "type": "int16"}}},
     "values", "exactly one of speed_rpm, speed_rad_s"),
    ({"values": {"torque_nm": {"address": 0, "type": "int32"},
                 "speed_rpm": {"address": 2, "type": "int16"},
                 "sample_countr": {"address": 3, "type": "int16"}}},
     "values.sample_countr", "not a value of a torque_sensor: did you mean sample_counter?"),
])
def test_a_bad_profile_names_the_key(change: dict, key: str, message: str) -> None:
    with pytest.raises(ProfileError) as error:
        parse_profile({**_sensor(), **change}, "my.toml")
    assert (error.value.source, error.value.key) == ("my.toml", key)
    assert message in error.value.message
    assert "\n" not in str(error.value)


def test_a_file_that_is_not_toml_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[device\nname = 1\n")
    with pytest.raises(ProfileError, match=r"bad\.toml: not TOML"):
        load_profile(path)


def test_adjacent_values_are_one_block_and_gaps_or_functions_split() -> None:
    profile = parse_profile(_sensor(
        power_w={"address": 3, "type": "int16"},
        sample_counter={"address": 10, "type": "uint32"},
        status={"address": 4, "type": "uint16", "function": 4},
    ), "t")
    blocks = [(b.function, b.address, b.count, b.names) for b in profile.read_blocks()]
    assert blocks == [(3, 0, 4, ("torque_nm", "speed_rpm", "power_w")),
                      (3, 10, 2, ("sample_counter",)), (4, 4, 1, ("status",))]
    assert [b.count for b in emulated_profile("torque_sensor").read_blocks()] == [9]


def _words_of_float(value: float, order: str) -> list[int]:
    high, low = struct.unpack(">HH", struct.pack(">f", value))
    return [high, low] if order == "high_first" else [low, high]


def test_float32_low_word_first_and_the_scaled_count_decode() -> None:
    floats = load_profile(DEVICES / "float32-lowfirst-sensor.toml")
    (block,) = floats.read_blocks()
    words = [*_words_of_float(12.5, "low_first"), *_words_of_float(-3.25, "low_first"),
             *_words_of_float(1000.0, "low_first"), 7, 0]
    assert compile_block(floats, block)(words) == {
        "torque_nm": 12.5, "speed_rad_s": -3.25, "power_w": 1000.0, "sample_counter": 7}
    counts = load_profile(DEVICES / "count2000-sensor.toml")
    (block,) = counts.read_blocks()
    decoded = compile_block(counts, block)([1500, 955])
    assert decoded["torque_nm"] == pytest.approx(50.0) and decoded["speed_rpm"] == 955
    assert compile_block(counts, block)([0, 0])["torque_nm"] == pytest.approx(-100.0)
    spec = counts.values["torque_nm"]
    assert encode_value(spec, 50.0, "high_first", clamp=True) == (1500,)
    assert encode_value(spec, 500.0, "high_first", clamp=True) == (2000,)  # saturates
    with pytest.raises(BadValue):
        encode_value(spec, 500.0, "high_first", clamp=False)


@pytest.mark.parametrize(("words", "message"), [
    ([*_words_of_float(math.nan, "low_first"), 0, 0, 0, 0, 0, 0], "torque_nm: nan is not a number"),
    ([0, 0, *_words_of_float(math.inf, "low_first"), 0, 0, 0, 0], "speed_rad_s: inf is not a num"),
])
def test_a_nan_or_infinite_float32_is_a_bad_value(words: list[int], message: str) -> None:
    floats = load_profile(DEVICES / "float32-lowfirst-sensor.toml")
    (block,) = floats.read_blocks()
    with pytest.raises(BadValue, match=message):
        compile_block(floats, block)(words)


def test_a_count_beyond_its_raw_range_is_a_bad_value() -> None:
    counts = load_profile(DEVICES / "count2000-sensor.toml")
    (block,) = counts.read_blocks()
    with pytest.raises(BadValue, match=r"torque_nm: raw 2001 outside \[0, 2000\]"):
        compile_block(counts, block)([2001, 0])


def _buffer(**change: object) -> dict:
    return {"address": 0x0100, "depth": 60, "values": {
        "torque_nm": {"type": "int16", "scale": 0.02},
        "speed_rad_s": {"type": "int16", "scale": 0.01}}, **change}


@pytest.mark.parametrize(("samples", "key", "message"), [
    (_buffer(values={"speed_rad_s": {"type": "int16"}}), "samples.values.torque_nm",
     "required, missing"),
    (_buffer(values={"torque_nm": {"type": "int16"}, "tourqe": {"type": "int16"}}),
     "samples.values.tourqe", "not a sample value"),
    (_buffer(depth=0), "samples.depth", "greater than or equal to 1"),
    (_buffer(address=0x0000), "samples", "is also values.torque_nm"),
    (_buffer(values={"torque_nm": {"type": "int16", "scale": 0.0}}), "samples.values.torque_nm",
     "scale must not be 0"),
    (_buffer(rate="2k"), "samples.rate", "unknown key"),
])
def test_a_bad_sample_buffer_names_the_key(samples: dict, key: str, message: str) -> None:
    with pytest.raises(ProfileError) as error:
        parse_profile({**_sensor(), "samples": samples}, "my.toml")
    assert error.value.source == "my.toml"
    assert (error.value.key or "").startswith(key), error.value
    assert message in error.value.message, error.value
    assert "\n" not in str(error.value)


def test_only_a_torque_sensor_has_a_sample_buffer() -> None:
    brake = load_profile(DEVICES / "brake-monitor-emulated.toml").model_dump(mode="json")
    brake["samples"] = _buffer()
    with pytest.raises(ProfileError, match="only a torque_sensor has a sample buffer"):
        parse_profile(brake, "brake.toml")


def test_a_value_encoder_gives_encode_value_s_words_for_every_shipped_value() -> None:
    """The emulators' encoders worked out once (``value_encoder``) saturate and round exactly
    as ``encode_value(..., clamp=True)``: every shipped profile's values and sample records,
    both word orders, values in range, on the limits, beyond them, NaN and infinities."""
    specs = [SAMPLE_INDEX]
    for path in sorted(DEVICES.glob("*.toml")):
        profile = load_profile(path)
        specs += profile.values.values()
        if profile.samples is not None:
            specs += profile.samples.value_specs().values()
    values = (0.0, -0.0, 0.5, 1.5, 2.5, -2.5, 123.456, -9876.5, 32767.6, 65535.4, 2.0**31 - 0.5,
              4294967295.0, 1e9, -1e9, 1e40, -1e40, 1e300, math.nan, math.inf, -math.inf)
    cases = 0
    for spec in specs:
        for order in ("high_first", "low_first"):
            encode = value_encoder(spec, order)
            for value in values:
                assert encode(value) == encode_value(spec, value, order, clamp=True), \
                    (spec, order, value)
                cases += 1
    assert len(specs) > 50 and cases == len(specs) * 2 * len(values)
