"""The sample buffer reader decodes 16-bit records as arrays: the same values, bit for bit, as
the per-value decoders it keeps for other record layouts."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.sensor_samples import SampleBufferReader
from wire.emulated import emulated_profile
from wire.profiles import SAMPLE_HEADER_WIDTH


@pytest.mark.parametrize("fresh", [0, 1, 7, 60])
def test_array_decoding_equals_the_per_value_decoders(fresh: int) -> None:
    profile = emulated_profile("torque_sensor")
    assert profile.samples is not None
    reader = SampleBufferReader(None, 1, profile)  # type: ignore[arg-type]  # no line needed
    assert reader._columns is not None  # int16 records: the array path
    rng = np.random.default_rng(28)  # fixed seed
    words = rng.integers(0, 0x10000, SAMPLE_HEADER_WIDTH + 60 * profile.samples.record_width)
    words[SAMPLE_HEADER_WIDTH] = 0x8000  # the most negative int16 in the newest record
    as_arrays = reader._decode(words.tolist(), fresh)
    reader._columns = None  # the per-value decoders
    one_by_one = reader._decode(words.tolist(), fresh)
    assert as_arrays.keys() == one_by_one.keys() == {"torque_nm", "speed_rad_s"}
    for name, values in one_by_one.items():
        assert values.dtype == as_arrays[name].dtype == np.float64
        np.testing.assert_array_equal(as_arrays[name], values)
        assert values.size == fresh
    if fresh == 60:
        assert as_arrays["torque_nm"][-1] == -32768 * 0.02
