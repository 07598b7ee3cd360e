"""The instruments are named in one place: the roster (``bench.instruments``). Everything else
in ``bench/`` iterates it; only the configuration (``bench/config/``: the keys a user writes)
spells the names out. A scan of every string literal of ``bench/`` finds none elsewhere.

Below ``bench`` (which ``sim`` never imports) each emulator names its own instrument, and the
simulated bench's line and the ``[[faults]]`` vocabulary are built from the emulators' own
registry (``LINE_EMULATORS``) and names: a scan of ``sim/`` finds the names only in the
emulators."""

from __future__ import annotations

import ast
from pathlib import Path

from bench.instruments import ROSTER

ROOT = Path(__file__).resolve().parents[3]
BENCH = ROOT / "bench"
SIM = ROOT / "sim"
OWNERS = ("instruments", "config")  # the roster, and the config's keys (its aliases)
# In sim/: the instruments' own emulators.
SIM_OWNERS = ("emulators/instruments.py", "emulators/motor_drive.py")
# The same word with another meaning (not an instrument): the physics modules compiled into
# the kernel (sim/load_controller.py, sim/sensor.py), named for its cache stamp.
OTHER_MEANINGS = {
    "sim/jit.py": "load_controller sensor",
}


def _names() -> set[str]:
    names = {r.key for r in ROSTER}
    names |= {r.profile_role for r in ROSTER if r.profile_role is not None}
    names |= {r.fault_device for r in ROSTER}
    return names


def _literals(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), str(path))
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef |
                                ast.AsyncFunctionDef)
                  and node.body and isinstance(node.body[0], ast.Expr)
                  and isinstance(node.body[0].value, ast.Constant)}
    return [(node.lineno, node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and id(node) not in docstrings]


def _found(root: Path, owned: tuple[str, ...]) -> list[str]:
    names, found = _names(), []
    for path in sorted(root.rglob("*.py")):
        relative = path.relative_to(root).as_posix()
        if relative in owned or relative.split("/")[0] in owned:
            continue
        where = f"{root.name}/{relative}"
        allowed = set(OTHER_MEANINGS.get(where, "").split())
        found += [f"{where}:{line}: {value!r}" for line, value in _literals(path)
                  if value in names and value not in allowed]
    return found


def test_no_module_outside_the_roster_and_the_config_names_an_instrument() -> None:
    names = _names()
    assert {"sensor", "load_controller", "brake_monitor", "drive", "torque_sensor"} <= names
    found = _found(BENCH, OWNERS)
    assert not found, "instrument names outside the roster:\n" + "\n".join(found)


def test_no_module_of_sim_but_the_emulators_names_an_instrument() -> None:
    found = _found(SIM, SIM_OWNERS)
    assert not found, "instrument names outside their emulators:\n" + "\n".join(found)


def test_the_scan_sees_a_name() -> None:
    """The scan is not blind: the emulators it skips do name their instruments."""
    values = {value for _, value in _literals(SIM / "emulators/instruments.py")}
    assert {"sensor", "load_controller", "brake_monitor"} <= values


def test_the_other_meanings_are_still_there() -> None:
    """An exception that is no longer needed is removed, not kept as a hole in the scan."""
    for where, words in OTHER_MEANINGS.items():
        values = {value for _, value in _literals(ROOT / where)}
        assert set(words.split()) <= values, where
