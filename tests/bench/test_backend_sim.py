"""The simulated backend: opening frees everything when it fails, and the ground truth comes
out of the emulated bench's step (the world is not patched)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from can.interfaces import virtual

import bench.backends.sim as sim_backend
from bench.backends.instruments import Instruments
from bench.config import DEFAULT_BENCH_CONFIG, Config, load_config, protocol_config_path
from bench.errors import ConfigError
from bench.recording import topics


def _config(*overrides: str) -> Config:
    return load_config([DEFAULT_BENCH_CONFIG, protocol_config_path("step-load")],
                       overrides).config


def _our_channels(config: Config) -> list[str]:
    prefix = f"{config.can.channel}-"
    return [str(c) for c in virtual.channels if str(c).startswith(prefix)]


@pytest.fixture
def own_tempdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The line emulator's temporary directories go here (other processes share /tmp)."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    return tmp_path


def _assert_nothing_left(config: Config, tmp: Path) -> None:
    assert not _our_channels(config), "a CAN bus was left open"
    assert not list(tmp.glob("iwm-bench-*")), "the line's temporary directory was left"


def test_a_bad_dbc_is_refused_and_nothing_is_left_open(own_tempdir: Path) -> None:
    dbc = own_tempdir / "broken.dbc"
    dbc.write_text("this is not a DBC file\n")
    config = _config(f"can.dbc={str(dbc)!r}")
    with pytest.raises(ConfigError, match=r"can\.dbc"):
        sim_backend.SimBackend(config, "virtual", "sim.toml")
    _assert_nothing_left(config, own_tempdir)


def test_a_failed_identify_frees_both_buses_and_the_line(
    own_tempdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(self: Instruments, source: str) -> None:
        assert _our_channels(config) and list(own_tempdir.glob("iwm-bench-*"))  # were open
        raise ConfigError(source, "rs485.units.sensor", "not a torque sensor")

    monkeypatch.setattr(Instruments, "identify", refuse)
    config = _config()
    with pytest.raises(ConfigError, match=r"rs485\.units\.sensor"):
        sim_backend.SimBackend(config, "virtual", "sim.toml")
    _assert_nothing_left(config, own_tempdir)


def test_a_host_bus_that_cannot_open_frees_the_drive_bus_and_the_line(
    own_tempdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    opened = []
    real = sim_backend._virtual_bus

    def second_fails(channel: str):  # type: ignore[no-untyped-def]
        if opened:
            raise OSError("no more buses")
        opened.append(channel)
        return real(channel)

    monkeypatch.setattr(sim_backend, "_virtual_bus", second_fails)
    config = _config()
    with pytest.raises(OSError, match="no more buses"):
        sim_backend.SimBackend(config, "virtual", "sim.toml")
    assert opened
    _assert_nothing_left(config, own_tempdir)


def test_ground_truth_is_every_step_once_without_patching_the_world() -> None:
    config = _config()
    backend = sim_backend.SimBackend(config, "virtual", "sim.toml")
    try:
        world = backend.bench.world
        assert "advance" not in vars(world)  # the class's own method: nothing patched
        backend.start()
        motor, brake, energy, p_dc = [], [], [], []
        for tick in range(1, 21):
            backend.advance_to(tick)
            for topic, columns in backend.take_ground_truth():
                if topic == topics.SIM_MOTOR:
                    motor.append(columns["t_s"])
                    p_dc.append(columns["p_dc_w"])
                elif topic == topics.SIM_BRAKE:
                    brake.append(columns["t_s"])
                else:
                    assert topic == topics.SIM_ENERGY
                    energy.append(columns)
        seconds = 20 / backend.tick_hz
        t = np.concatenate(motor)
        steps = world.steps_for(seconds)
        np.testing.assert_allclose(t, np.arange(1, steps + 1) * world.dt_s, rtol=0, atol=1e-12)
        assert np.concatenate(brake).size == round(seconds * 1000)  # 1 kHz brake rows
        # /sim/energy: once a block, the DC energy drawn so far (the sum of the step means)
        assert [float(e["t_s"][0]) for e in energy] == [float(m[-1]) for m in motor]
        assert energy[-1]["e_dc_j"][0] == pytest.approx(np.concatenate(p_dc).sum() * world.dt_s)
        assert list(backend.take_ground_truth()) == []
    finally:
        backend.close()
    assert not _our_channels(config)
