"""The headless Chromium both browser tests drive: Debian's chromium and chromedriver, installed
by ``.ci/install-chromium`` where root and apt-get allow; otherwise each test skips saying why."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def chromium() -> tuple[str, str]:
    """The paths of ``chromium`` and ``chromedriver``."""
    done = subprocess.run([str(REPO / ".ci" / "install-chromium")], capture_output=True,
                          text=True, timeout=1200)
    browser, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if done.returncode != 0 or browser is None or driver is None:
        pytest.skip(f"no headless Chromium: {done.stderr.strip() or 'not installed'}")
    return browser, driver
