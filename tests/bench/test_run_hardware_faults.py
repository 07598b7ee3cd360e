"""The fault kinds on the hardware backend, at the shipped limits (but for the lateness limit:
``NOT_ABOUT_TIMING_LATENESS_S``), in real time: for each device a
``bench sim serve --faults-on-signal --set faults=[...]`` in a process of its own and ``bench run
step-load --config <the example hardware config>`` in another (nothing simulated in the run's
process). Once the run's recording shows the load applied (the e-stop: before the load), the
test sends the served bench SIGUSR1, which opens the fault's window there. Each run must end
exit 4 with the trip naming the device, the load released before the drive is disabled (in the
recording, read back with the ``mcap`` package), both steps confirmed, and the reason in the
recording.

The four served benches start together (their start-up is most of the cost); the four runs then
go one at a time, so that each has the machine to itself as far as this test is concerned.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from tests.served_bench import (
    NOT_ABOUT_TIMING_LATENESS_S,
    ServedProcess,
    hardware_config,
)
from tests.starved import (
    raise_if_run_starved,
    until_not_starved,
    wait_for_bench_time_unless_starved,
)

pytestmark = pytest.mark.timeout(400)  # five processes; this VM is shared

# device -> (its fault from the signal on, the trip's cause, what the trip's message says)
CASES = {
    "sensor": ('{device="sensor",kind="stuck_value",start_s=0.0}', "watchdog",
               "comms watchdog: no fresh sensor sample"),
    "load_controller": ('{device="load_controller",kind="estop",start_s=0.0}', "estop",
                        "load controller reports its e-stop input"),
    "brake_monitor": ('{device="brake_monitor",kind="brake_over_temperature",start_s=0.0}',
                      "brake_over_temperature", "brake coil temperature 150 °C above the limit"),
    "drive": ('{device="drive",kind="health_silence",start_s=0.0}', "watchdog",
              "comms watchdog: no drive health frame (DRIVE_STATUS2)"),
}
ARM_AT_S = 1.0  # bench time: half a second into the load (the step at 0.5 s)
STEP_S = 0.5
# The load controller's e-stop frees the brake: under the 100 Nm load the motor then gains
# ~38 rad/s in 2 ms (100 Nm on 0.0053 kg m^2), so the over-speed limit and the e-stop status
# (a slow read) race. It is opened before the load instead, where only the e-stop can trip.
ARM_UNLOADED = {"load_controller": (0.6, 2.5)}  # device -> (arm at, the load step at), s


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, ServedProcess]]:
    """One served bench per device, its fault held until SIGUSR1; the drive's shipped heartbeat
    timeout (0.2 s)."""
    benches: dict[str, ServedProcess] = {}
    try:
        for device in CASES:
            benches[device] = _starting(device, tmp_path_factory.mktemp(f"served-{device}"))
        for bench in benches.values():
            bench.ready()
        yield benches
    finally:
        for bench in benches.values():
            bench.child.stop()


def _events(path: Path) -> list[str]:
    """The recording's ``/bench/events`` messages, by the ``mcap`` package, in log-time order."""
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [proto.message for _s, _c, _m, proto in
                reader.iter_decoded_messages(topics=["/bench/events"], log_time_order=True)]


def _starting(device: str, where: Path) -> ServedProcess:
    """A served bench of ``device``'s case (its fault held until SIGUSR1), starting."""
    return ServedProcess(where / "rs485", "--faults-on-signal",
                         "--set", f"faults=[{CASES[device][0]}]", shipped=True)


def _served_for(device: str, where: Path) -> ServedProcess:
    """A served bench of ``device``'s case, ready."""
    bench = _starting(device, where)
    try:
        bench.ready()
    except BaseException:
        bench.child.stop()
        raise
    return bench


def _faulted_run(bench: ServedProcess, device: str,
                 where: Path) -> tuple[Path, subprocess.Popen[str], str]:
    """A run against ``bench`` whose fault opens at the case's moment: (out, run, stderr);
    :class:`Starved` if a host stall, not the fault, tripped it first."""
    arm_s, step_s = ARM_UNLOADED.get(device, (ARM_AT_S, STEP_S))
    config = hardware_config(where, bench.link, bench.group, shipped=True,
                             max_lateness_s=NOT_ABOUT_TIMING_LATENESS_S)
    out = where / "run"
    run = subprocess.Popen(
        [sys.executable, "-m", "bench", "run", "step-load", "--config", str(config),
         "--out", str(out), "--json", "--set", "protocol.duration_s=4.0",
         "--set", f"protocol.step_time_s={step_s}"],
        cwd=where, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_bench_time_unless_starved(out, run, arm_s)
        os.kill(bench.child.pid, signal.SIGUSR1)  # the fault's window opens on the served bench
        _, stderr = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(timeout=10)
    if run.returncode == 4:
        raise_if_run_starved(out)
    return out, run, stderr


@pytest.mark.parametrize("device", list(CASES))
def test_a_fault_on_the_served_bench_trips_the_hardware_run_naming_it(
        device: str, served: dict[str, ServedProcess], tmp_path: Path) -> None:
    """A run the machine starved (a host stall before the fault) is tried again against a new
    served bench (``tests.starved``): the first one's fault window is open by then."""
    _, cause, says = CASES[device]
    arm_s, _ = ARM_UNLOADED.get(device, (ARM_AT_S, STEP_S))

    def attempt(n: int) -> tuple[Path, subprocess.Popen[str], str]:
        where = tmp_path / f"attempt{n}"
        where.mkdir()
        if n == 0:
            return _faulted_run(served[device], device, where)
        bench = _served_for(device, where)
        try:
            return _faulted_run(bench, device, where)
        finally:
            bench.child.stop()

    out, run, stderr = until_not_starved(attempt)
    summary = json.loads((out / "summary.json").read_text())
    why = (summary["reason"], stderr)
    assert run.returncode == 4, why
    assert summary["status"] == "abort" and summary["backend"] == "hardware", why
    trip = summary["trip"]
    assert trip is not None and trip["cause"] == cause and trip["message"].startswith(says), why
    # tripped by the fault, after the signal: the loop ran past the moment it was sent
    assert arm_s < summary["ticks"] / 100.0 < 4.0, (summary["ticks"], why)
    steps = summary["safe_sequence"]
    assert [s["name"] for s in steps] == ["release load", "disable drive"], steps
    assert all(s["confirmed"] for s in steps), steps
    events = _events(out / "run.mcap")
    release = events.index("safe sequence: release load")
    disable = events.index("safe sequence: disable drive")
    assert release < disable, events
    assert any(trip["message"] in e for e in events[:release]), events  # the reason, first
