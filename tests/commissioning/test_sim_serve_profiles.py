"""``bench sim serve --profile`` serving the published profiles (the DYN-200 as the sensor, an
MB8ART and an SDM120 at unit ids of their own, by the generic emulator), in another process;
``bench scan`` and ``bench probe`` against it at every parity (even parity used to be a
``termios.error`` traceback on this very line), and "no identity" for the DYN-200, which has
none (its measurement words are never shown as one)."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.served_bench import serve

pytestmark = pytest.mark.timeout(240)


@pytest.fixture(scope="module")
def line(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    with serve(tmp_path_factory.mktemp("served"), "--profile", "sensor=dyn200",
               "--profile", "21=mb8art", "--profile", "22=eastron-sdm120") as (link, _):
        yield link


def bench(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], capture_output=True,
                          text=True, timeout=120)


def test_scan_names_the_served_profiles_at_n_e_and_o(line: Path) -> None:
    done = bench("scan", "--port", str(line), "--units", "1-3,21-22", "--baud", "115200",
                 "--timeout", "0.2", "--json")  # the default parities: N, E, O
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout)["found"]
    named = {(f["unit"], f["parity"]): f["profile"] for f in found}
    for parity in "NEO":
        assert named[(1, parity)] is None  # the DYN-200: no identity register
        assert named[(2, parity)] == "load-controller-emulated"
        assert named[(21, parity)] == "mb8art" and named[(22, parity)] == "eastron-sdm120"
    assert all(f["identity"] is None for f in found if f["unit"] == 1)


def test_probe_at_even_parity_reads_the_served_instruments(line: Path) -> None:
    for unit, profile in (("1", "dyn200"), ("21", "mb8art"), ("22", "eastron-sdm120")):
        done = bench("probe", "--port", str(line), "--unit", unit, "--profile", profile,
                     "--parity", "E", "--count", "2", "--json")
        assert done.returncode == 0, done.stderr
        report = json.loads(done.stdout)
        assert report["errors"] == {}
    assert report["values"]["voltage_v"] is not None


def test_a_bad_unit_profile_option_is_one_line_exit_2() -> None:
    done = bench("sim", "serve", "--profile", "300=mb8art", "--duration", "1")
    assert done.returncode == 2
    assert "a unit id 1..247" in done.stderr and "Traceback" not in done.stderr
    missing = bench("sim", "serve", "--profile", "21=no-such-profile", "--duration", "1")
    assert missing.returncode == 3 and "no profile 'no-such-profile'" in missing.stderr
