"""Package layout that pyproject.toml cannot express: the top-level ``configs/`` presets ship
inside the wheel as the package ``bench.presets`` and the DBC under ``configs/can/`` as
``wire.dbc`` (both read with ``importlib.resources``; the editable install maps the same)."""

from pathlib import Path

from setuptools import find_packages, setup

PRESET_GROUPS = sorted(d.name for d in Path(__file__).parent.joinpath("configs").iterdir()
                       if d.is_dir() and not d.name.startswith("__"))

setup(
    packages=[*find_packages(include=["bench*", "drivers*", "sim*", "wire*"]), "bench.presets",
              *(f"bench.presets.{group}" for group in PRESET_GROUPS), "wire.dbc"],
    package_dir={"bench.presets": "configs", "wire.dbc": "configs/can"},
    package_data={"": ["py.typed"], "bench.presets": ["*/*.toml"], "wire.dbc": ["*.dbc"],
                  "bench.catalogue": ["migrations/script.py.mako"]},
)
