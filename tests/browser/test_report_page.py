"""``bench report``'s HTML page in a real browser: headless Chromium (the Debian package, driven
through its chromedriver by selenium, as ``test_web_viewer.py``), opened from the file itself.

The page must load with no console message at all at level SEVERE or WARNING (it has no script
and asks nothing of any server), show its figure decoded at its full size (1600 x 900, drawn,
not a broken image), and show the run's checks and events.

Not part of the default suite (``make test-browser``); skipped with the reason when Chromium
cannot be installed (``.ci/install-chromium``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FLAGS = ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1600,900",
         "--host-resolver-rules=MAP * ~NOTFOUND")
FIGURES_JS = """
return Array.from(document.images).map(img => ({
    id: img.id, complete: img.complete, width: img.naturalWidth, height: img.naturalHeight,
    shown: img.getBoundingClientRect().width > 0 && img.getBoundingClientRect().height > 0}));
"""


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real short step-load of the simulated bench and its report page."""
    base = tmp_path_factory.mktemp("report")
    env = {k: v for k, v in os.environ.items() if k != "BENCH_CATALOGUE"}
    env["PYTHONPATH"] = str(REPO)
    run = base / "run"
    for args in (["run", "step-load", "--out", str(run), "--dut", "SN-BROWSER", "--set",
                  "protocol.duration_s=3.5", "--json"],
                 ["report", str(run), "--out", str(base / "report.html")]):
        done = subprocess.run([sys.executable, "-m", "bench", *args], cwd=base, env=env,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
    return base / "report.html"


@pytest.mark.timeout(900)
def test_the_report_page_shows_its_figures_without_console_errors(
        chromium: tuple[str, str], report: Path) -> None:
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    options = webdriver.ChromeOptions()
    options.binary_location = chromium[0]
    for flag in FLAGS:
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=chromium[1]), options=options)
    try:
        driver.set_page_load_timeout(300)
        driver.get(report.as_uri())
        figures = driver.execute_script(FIGURES_JS)
        text = driver.find_element(By.TAG_NAME, "body").text
        logs = driver.get_log("browser")
    finally:
        driver.quit()
    problems = [entry for entry in logs if entry.get("level") in ("SEVERE", "WARNING")]
    assert problems == [], problems
    assert figures == [{"id": "speed-torque", "complete": True, "width": 1600, "height": 900,
                        "shown": True}], figures
    for needle in ("SN-BROWSER", "loaded_torque_mean", "PASS", "run ended: success",
                   "Bus statistics"):
        assert needle in text, needle
