"""The wheel a user would install: built with ``pip wheel``, installed into a fresh venv (no
system site-packages), and used from an empty directory with no checkout in sight: presets, DBC
and figures come from the package.

The dependencies come from a venv filled from the wheel's own metadata (``install WHEEL``, then
the project uninstalled), at the versions of the lock where the Makefile's uv is there (``uv pip
install -c`` the test venv's own versions: seconds from uv's cache), else by pip from the ranges:
made once per set of declared requirements and versions and shared by every checkout on the
machine (``~/.cache/iwm-bench``, under a lock). The fresh venv sees it through a ``.pth`` file, so
an import that is not declared fails here as it would for a user.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "iwm-bench"

pytestmark = [pytest.mark.slow, pytest.mark.timeout(2400)]  # a first install takes minutes


def _run(*args: str | Path, cwd: Path | None = None, timeout: float = 1800) -> str:
    # PYTHONDONTWRITEBYTECODE (the suite's) off: the venvs here keep the byte code of what they
    # import, as a user's do; with it, every command compiled numpy, scipy and matplotlib afresh
    dropped = ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONDONTWRITEBYTECODE")
    env = {k: v for k, v in os.environ.items() if k not in dropped}
    env |= {"UV_PYTHON_DOWNLOADS": "never", "UV_NO_CONFIG": "1"}  # as the Makefile runs uv
    done = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert done.returncode == 0, f"{args} exited {done.returncode}:\n{done.stdout}{done.stderr}"
    return done.stdout


def _requirements(wheel: Path) -> str:
    with zipfile.ZipFile(wheel) as archive:
        name = next(n for n in archive.namelist() if n.endswith(".dist-info/METADATA"))
        metadata = archive.read(name).decode()
    lines = [line for line in metadata.splitlines() if line.startswith("Requires-Dist:")]
    return "\n".join([sys.version, *lines])


def _site_packages(venv: Path) -> Path:
    relative = Path(sysconfig.get_path("purelib")).relative_to(sys.prefix)
    return venv / relative


def _uv() -> Path | None:
    """The Makefile's pinned uv (``.tools/uv-VERSION/bin/uv``), if this checkout has it."""
    found = sorted(REPO.glob(".tools/uv-*/bin/uv"))
    return found[-1] if found else None


def _dependencies(wheel: Path, base: str) -> Path:
    """The site-packages of a venv holding exactly what installing ``wheel`` brings in."""
    uv = _uv()
    pins = _run(sys.executable, "-m", "pip", "freeze", "--exclude-editable") if uv else ""
    digest = hashlib.sha256((_requirements(wheel) + pins).encode()).hexdigest()[:16]
    deps = CACHE / f"wheel-deps-{digest}"
    CACHE.mkdir(parents=True, exist_ok=True)
    with (CACHE / "wheel-deps.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (deps / "complete").exists():
            shutil.rmtree(deps, ignore_errors=True)
            python = deps / "bin" / "python"
            if uv is None:
                _run(base, "-m", "venv", deps)
                _run(python, "-m", "pip", "install", "--quiet", "--no-compile", wheel)
                _run(python, "-m", "pip", "uninstall", "--quiet", "-y", "iwm-bench")
            else:
                _run(base, "-m", "venv", "--without-pip", deps)
                (deps / "pins.txt").write_text(pins)
                _run(uv, "pip", "install", "--quiet", "--python", python, "-c",
                     deps / "pins.txt", wheel)
                _run(uv, "pip", "uninstall", "--quiet", "--python", python, "iwm-bench")
            (deps / "complete").write_text(digest)
    return _site_packages(deps)


@pytest.fixture(scope="session")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The ``bin`` of a fresh venv with this checkout's wheel installed."""
    dist = tmp_path_factory.mktemp("dist")
    _run(sys.executable, "-m", "pip", "wheel", REPO, "--no-deps", "--quiet", "-w", dist)
    wheel = next(dist.glob("iwm_bench-*.whl"))
    base = getattr(sys, "_base_executable", sys.executable)
    dependencies = _dependencies(wheel, base)
    venv = tmp_path_factory.mktemp("venv") / "user"
    _run(base, "-m", "venv", "--without-pip", venv)
    (_site_packages(venv) / "dependencies.pth").write_text(f"{dependencies}\n")
    _run(sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install",
         "--quiet", "--no-deps", wheel)  # byte-compiled, as pip does for a user
    yield venv / "bin"


def test_the_wheel_carries_presets_and_dbc(installed: Path, tmp_path: Path) -> None:
    location = _run(installed / "python", "-c",
                    "import bench, drivers.motor_drive as d; from bench.config import CONFIG_DIR;"
                    "print(bench.__file__); print(CONFIG_DIR); print(d.DEFAULT_DBC)",
                    cwd=tmp_path).split()  # not the checkout: python -c imports from the cwd
    site = _site_packages(installed.parent)
    assert all(Path(p).is_relative_to(site) for p in location), location
    assert (Path(location[1]) / "bench" / "sim.toml").is_file()
    assert Path(location[2]).is_file()
    system = _run(installed / "python", "-c", "import sys; print(sys.prefix != sys.base_prefix)",
                  cwd=tmp_path)
    assert system.strip() == "True"


def test_from_an_empty_directory_check_run_and_paper_work(installed: Path,
                                                          tmp_path: Path) -> None:
    bench = installed / "bench"
    checked = _run(bench, "check", cwd=tmp_path)
    assert "configs/bench/sim.toml: valid" in checked
    assert "configs/protocols/step-load.toml: valid" in checked
    ran = _run(bench, "run", "step-load", cwd=tmp_path)
    assert "step-load: success" in ran
    run_dirs = list((tmp_path / "runs").glob("*-step-load"))
    assert len(run_dirs) == 1 and (run_dirs[0] / "run.mcap").is_file()
    # the run is in runs/catalogue.sqlite, made by the migrations the wheel carries
    listed = json.loads(_run(bench, "runs", "list", "--json", cwd=tmp_path))
    assert [row["run_dir"] for row in listed] == [str(run_dirs[0].resolve())]
    _run(bench, "paper", "--quick", "--out", "paper", cwd=tmp_path)
    report = (tmp_path / "paper" / "report.md").read_text()
    assert "configs/bench/sim.toml" in report
    for machine_path in (str(tmp_path), str(installed.parent), str(REPO)):  # nothing of here
        assert machine_path not in report
    for name in ("figures/fig04_torque.png", "replay/fig10_ft.png"):
        assert (tmp_path / "paper" / name).read_bytes()[:4] == b"\x89PNG"
