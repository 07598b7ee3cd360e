"""The web viewer in a real browser: ``bench view RUN.mcap --serve`` opened in headless Chromium
(the Debian package, driven through its chromedriver by selenium).

The page must load the Rerun viewer: the app starts (index.html's loading screen gives way to the
viewer's canvas), and the viewer's own state (its viewer-control ``GetViewerState``, read in the
page) holds our recording up to its last sample, in the bench layout, with no view reporting a
problem. Its console must show no error from our data, and a screenshot must not be blank.

Not part of the default suite (``make test-browser``; ``.ci/run`` runs it where Chromium is
installed). Chromium is installed by ``.ci/install-chromium``; when that cannot be done the test
is skipped with its reason. ``BENCH_BROWSER_SCREENSHOT=FILE.png`` keeps the screenshot, with the
browser console beside it (``FILE.console.txt``).

There is no GPU here: Chromium renders WebGL2 with SwiftShader on the CPU. On this 2-core
machine the viewer's 43 MB wasm starts in 7-12 s (about 2 minutes once, at load average 10),
then taking in and drawing the 3 s run costs about a minute of CPU (mostly SwiftShader, in
Chromium's GPU process); the more the machine runs besides, the longer all of that takes, and
meanwhile the page may not answer chromedriver (a screenshot gives up after 10 s). So the test
asks the page cheap questions (a line of script) until the viewer holds the whole recording,
takes screenshots only then, and on failure says which step it was in, what the page showed and
what the console said.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

REPO = Path(__file__).resolve().parents[2]
URL = re.compile(r"(http://127\.0\.0\.1:\d+/\?url=\S+)")
# The browser's own complaints, not about our data: no GPU in a headless VM, no favicon.
IGNORED = ("favicon.ico", "WebGPU", "webgpu", "GPU stall", "GroupMarkerNotSet",
           "Automatic fallback to software WebGL")
# A request that failed: "URL - Failed to load resource: net::ERR_...".
FAILED_LOAD = re.compile(r"^(\S+) - Failed to load resource:")
FETCH_FAILED = "TypeError: Failed to fetch"
LOCAL = re.compile(r"^[a-z+]+://127\.0\.0\.1[:/]")
# index.html's own request to the internet (its font's stylesheet): not a fetch, no TypeError.
PAGE_REQUESTS = ("https://fonts.googleapis.com/",)
START_TIMEOUT_S = 900.0  # the page until the viewer app has started (wasm compiled, WebGL up)
DATA_TIMEOUT_S = 300.0  # then until the whole recording is in the viewer, in the bench layout
PICTURE_TIMEOUT_S = 600.0  # then until two screenshots in a row show the same, not blank
CHROMIUM_FLAGS = (
    "--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1600,900",
    # WebGL2 on the CPU (SwiftShader through ANGLE), opted into: Chromium's automatic fallback to
    # it is deprecated.
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    # The page reaches this machine only: the viewer's own requests to the internet (fonts, its
    # update check, examples, analytics) fail at once, the same with or without a network.
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)
# What the page shows, read in the page: index.html's loading/error text, whether the app has
# started (index.html sets ``window._handle`` then), and the viewer's state (protobuf bytes).
PAGE_JS = """
const text = document.getElementById('center_text');
const canvas = document.getElementById('the_canvas_id');
const handle = window._handle;
let state = null;
let panicked = false;
if (handle) {
    panicked = handle.has_panicked();
    if (!panicked) {
        try { state = Array.from(handle.viewer_state()); } catch (e) { state = null; }
    }
}
return {text: text ? text.innerText.replace(/\\s+/g, ' ').trim() : null,
        text_shown: text ? text.classList.contains('visible') : false,
        canvas: canvas ? canvas.className : null, started: !!handle, panicked: panicked,
        state: state};
"""
# Words of index.html's pages for a viewer that will not start.
FATAL = ("An error occurred during loading", "Rerun has crashed", "too old to run")


def _env() -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    for name in ("DISPLAY", "WAYLAND_DISPLAY"):
        env.pop(name, None)
    return env


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real step-load run of the simulated bench: all four panels and the events."""
    out = tmp_path_factory.mktemp("browser") / "run"
    done = subprocess.run([sys.executable, "-m", "bench", "run", "step-load", "--out", str(out),
                           "--set", "protocol.duration_s=3"], env=_env(), capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, f"bench run step-load: exit {done.returncode}\n{done.stderr}"
    return out / "run.mcap"


@pytest.fixture
def served(recording: Path, tmp_path: Path) -> Iterator[str]:
    """``bench view RUN.mcap --serve``, its output in files (a pipe nobody reads can fill up and
    stop it mid-stream); yields the URL it prints."""
    out, err = tmp_path / "view.out", tmp_path / "view.err"
    with out.open("w") as stdout, err.open("w") as stderr:
        child = subprocess.Popen([sys.executable, "-m", "bench", "view", str(recording),
                                  "--serve"], stdout=stdout, stderr=stderr,
                                 stdin=subprocess.DEVNULL, text=True, env=_env())
    try:
        deadline = time.monotonic() + 120
        while not (match := URL.search(out.read_text())):
            assert child.poll() is None, \
                f"bench view --serve exited {child.returncode}: {err.read_text()[-2000:]}"
            assert time.monotonic() < deadline, \
                f"no viewer URL from bench view --serve in 120 s: {out.read_text()!r}"
            time.sleep(0.2)
        yield match.group(1)
    finally:
        child.send_signal(signal.SIGINT)
        try:
            child.wait(timeout=20)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


# The viewer's state ------------------------------------------------------------------------------

def _varint(data: bytes, at: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[at]
        at += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, at


def _fields(data: bytes) -> Iterator[tuple[int, Any]]:
    """One protobuf message's (field number, value): a varint as int, anything else as bytes."""
    at = 0
    while at < len(data):
        key, at = _varint(data, at)
        number, wire = key >> 3, key & 7
        value: Any
        if wire == 0:
            value, at = _varint(data, at)
        elif wire == 2:
            size, at = _varint(data, at)
            value, at = data[at:at + size], at + size
        elif wire in (1, 5):
            size = 8 if wire == 1 else 4
            value, at = data[at:at + size], at + size
        else:
            raise ValueError(f"protobuf wire type {wire} at byte {at}")
        yield number, value


def _first(data: bytes, number: int, default: Any) -> Any:
    return next((value for n, value in _fields(data) if n == number), default)


@dataclass
class ViewerState:
    """What the viewer shows (rerun 0.41's ``GetViewerStateResponse``, viewer_control.proto):
    each open recording's timelines with the last time on each (None: no data yet), and each
    view of the blueprint with what it reports ("severity: summary")."""

    recordings: dict[str, dict[str, int | None]] = field(default_factory=dict)
    views: dict[str, list[str]] = field(default_factory=dict)

    @classmethod
    def parse(cls, data: bytes) -> ViewerState:
        state = cls()
        for number, value in _fields(data):
            if number == 3:  # ViewerRecording: store_id 1, timelines 2
                timelines: dict[str, int | None] = {}
                for n, timeline in _fields(value):
                    if n == 2:  # ViewerTimeline: timeline 1 (name 1), time_range 3 (end 2)
                        name = _first(_first(timeline, 1, b""), 1, b"").decode()
                        span = _first(timeline, 3, None)
                        timelines[name] = None if span is None else _first(span, 2, 0)
                state.recordings[_first(value, 1, b"").decode()] = timelines
            elif number == 5:  # ViewerView: name 3, reports 6 (severity 1, summary 2)
                state.views[_first(value, 3, b"").decode()] = [
                    f"{_first(report, 1, b'').decode()}: {_first(report, 2, b'').decode()}"
                    for n, report in _fields(value) if n == 6]
        return state

    def recording_end(self, application_id: str, timeline: str) -> int | None:
        """The last time on ``timeline`` of the recording of ``application_id``, if open."""
        ends = [timelines.get(timeline) for store, timelines in self.recordings.items()
                if store.startswith(f"Recording:{application_id}:")]
        return max((end for end in ends if end is not None), default=None)


# Pictures and the console ------------------------------------------------------------------------

def _pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=np.float64)


def shows_something(picture: np.ndarray | None) -> bool:
    """Not a blank page: not a uniform fill, nor index.html's loading text on its dark ground."""
    return picture is not None and picture.std() > 20 and \
        len(np.unique(picture.reshape(-1, 3), axis=0)) > 200


def _describe(picture: np.ndarray | None) -> str:
    if picture is None:
        return "no screenshot"
    colours = len(np.unique(picture.reshape(-1, 3), axis=0))
    return f"{picture.shape[1]}x{picture.shape[0]}, std {picture.std():.1f}, {colours} colours"


def our_errors(logs: list[dict[str, Any]]) -> list[str]:
    """The console's errors that are not the browser's nor the offline internet's.

    A request to a host other than 127.0.0.1 fails by construction (CHROMIUM_FLAGS), and the
    viewer reports each of its own failed fetches (all but index.html's PAGE_REQUESTS) once more
    as a TypeError; those are not about our data. A failed request to 127.0.0.1 (the viewer,
    our recording's stream) is, and so is a failed fetch beyond the failed outside fetches, and
    every other error.
    """
    severe = [entry["message"] for entry in logs if entry["level"] == "SEVERE"
              and not any(word in entry["message"] for word in IGNORED)]
    outside = [message for message in severe
               if (failed := FAILED_LOAD.match(message)) and not LOCAL.match(failed.group(1))]
    fetched = [message for message in outside if not message.startswith(PAGE_REQUESTS)]
    fetches = [message for message in severe if FETCH_FAILED in message]
    errors = [message for message in severe if message not in outside and message not in fetches]
    return errors + fetches[len(fetched):]


def _load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


# The browser -------------------------------------------------------------------------------------

class _Browser:
    """The page, asked without hanging on a renderer that does not answer, with a record of what
    it last showed and of its console, for the failure messages."""

    def __init__(self, driver: Any) -> None:
        self.driver = driver
        self.logs: list[dict[str, Any]] = []
        self.page: dict[str, Any] | None = None
        self.asked = self.answered = 0
        self.started = time.monotonic()
        self.steps: list[tuple[str, float]] = []

    def _ask(self, call: Callable[[], Any]) -> Any:
        from selenium.common.exceptions import TimeoutException
        from urllib3.exceptions import TimeoutError as Urllib3Timeout

        self.asked += 1
        try:
            answer = call()
        except (TimeoutException, Urllib3Timeout):  # the renderer is busy (compiling, WebGL)
            return None
        self.answered += 1
        return answer

    def look(self) -> dict[str, Any] | None:
        page = self._ask(lambda: self.driver.execute_script(PAGE_JS))
        if page is not None:
            self.page = page
            self.logs += self._ask(lambda: self.driver.get_log("browser")) or []
        return page

    def state(self) -> ViewerState | None:
        raw = (self.page or {}).get("state")
        return None if raw is None else ViewerState.parse(bytes(raw))

    def screenshot(self) -> np.ndarray | None:
        png = self._ask(self.driver.get_screenshot_as_png)
        return None if png is None else _pixels(png)

    def step(self, name: str) -> None:
        self.steps.append((name, time.monotonic()))

    def wait(self, what: str, timeout_s: float, done: Callable[[dict[str, Any]], bool]) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            page = self.look()
            if page is not None:
                fatal = [word for word in FATAL if word in (page["text"] or "")]
                assert not fatal and not page["panicked"], \
                    f"the viewer failed while waiting for {what}: {self.report()}"
                if done(page):
                    self.step(what)
                    return
            assert time.monotonic() < deadline, \
                f"no {what} after {timeout_s:.0f} s: {self.report()}"
            time.sleep(2)

    def timeline(self) -> str:
        """``viewer started +60 s, ...``: each step's time after the one before."""
        times = [self.started, *(at for _, at in self.steps)]
        return ", ".join(f"{name} +{at - before:.0f} s"
                         for (name, at), before in zip(self.steps, times, strict=False))

    def report(self) -> str:
        page = {key: value for key, value in (self.page or {}).items() if key != "state"}
        lines = [f"after {time.monotonic() - self.started:.0f} s ({self.timeline()}) the "
                 f"renderer answered {self.answered} of {self.asked} requests; load average "
                 f"{_load()}", f"the page showed {page or 'nothing yet'}",
                 f"the viewer's state: {self.state()}"]
        console = [f"{entry['level']} {entry['message'][:300]}" for entry in self.logs
                   if entry["level"] in ("SEVERE", "WARNING", "INFO")
                   or any(step in entry["message"] for step in
                          ("loading wasm", "Wasm loaded", "App started"))]
        return "\n".join([*lines, "console:", *console[-40:]])


def _layout() -> tuple[str, list[str]]:
    """The application id and the names of the views the viewer must show (bench.viewer)."""
    from bench.viewer.blueprint import bench_views
    from bench.viewer.live import APPLICATION_ID

    return APPLICATION_ID, [*(str(view.name) for view in bench_views()), "Events"]


def _end_ns(recording: Path) -> int:
    """The recording's last bench time (its ``bench_time`` timeline in Rerun), in ns."""
    from bench.recording import read_recording

    return round(read_recording(recording, warn=False).end_time_s * 1e9)


@pytest.mark.timeout(2400)
def test_the_web_viewer_shows_the_run(chromium: tuple[str, str], recording: Path, served: str,
                                      tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    from bench.recording.topics import BENCH_TIMELINE

    application, views = _layout()
    end_ns = _end_ns(recording)
    options = webdriver.ChromeOptions()
    options.binary_location = chromium[0]
    for argument in CHROMIUM_FLAGS:
        options.add_argument(argument)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    shot = Path(os.environ.get("BENCH_BROWSER_SCREENSHOT", tmp_path / "viewer.png"))
    console = shot.with_suffix(".console.txt")
    driver = webdriver.Chrome(service=Service(executable_path=chromium[1]), options=options)
    browser = _Browser(driver)

    def whole_recording(page: dict[str, Any]) -> bool:
        state = browser.state()
        end = None if state is None else state.recording_end(application, BENCH_TIMELINE)
        return state is not None and end is not None and abs(end - end_ns) <= 1_000_000 \
            and all(view in state.views for view in views)

    try:
        driver.set_page_load_timeout(300)
        driver.set_script_timeout(30)
        driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
            "width": 1600, "height": 900, "deviceScaleFactor": 1, "mobile": False})
        driver.get(served)
        assert driver.title == "Rerun Viewer", driver.title
        browser.step("page")
        # 1. The app starts: the wasm is fetched and compiled, the renderer (WebGL2) is up, and
        # index.html swaps its loading text for the viewer's canvas.
        browser.wait("viewer started", START_TIMEOUT_S, lambda page: page["started"]
                     and page["canvas"] == "visible" and not page["text_shown"])
        # 2. The viewer holds our recording, to its last sample, in the bench layout.
        browser.wait("whole recording in the viewer", DATA_TIMEOUT_S, whole_recording)
        # 3. It has drawn it: two screenshots in a row the same, and not blank.
        deadline = time.monotonic() + PICTURE_TIMEOUT_S
        before = picture = None
        while not (shows_something(picture) and before is not None
                   and np.array_equal(before, picture)):
            assert time.monotonic() < deadline, \
                f"no steady picture after {PICTURE_TIMEOUT_S:.0f} s: {_describe(picture)} " \
                f"({shot})\n{browser.report()}"
            time.sleep(3)
            before, picture = picture, browser.screenshot()
            if picture is not None:
                Image.fromarray(picture.astype(np.uint8)).save(shot)
        browser.step("steady picture")
        browser.look()  # the state and the console to the end
    finally:
        try:
            console.write_text("".join(f"{entry['level']} {entry['message']}\n"
                                       for entry in browser.logs))
        finally:
            driver.quit()
    assert picture is not None and picture.shape[:2] == (900, 1600), _describe(picture)
    state = browser.state()
    assert state is not None, browser.report()
    reports = {view: said for view, said in state.views.items() if said}
    assert not reports, f"views report problems with our data: {reports}"
    errors = our_errors(browser.logs)
    assert not errors, f"{len(errors)} console errors ({console}): {errors}"
    with capsys.disabled():  # how long each step took, for the CI log
        print(f"\nweb viewer: {browser.timeline()}; {len(state.views)} views, {BENCH_TIMELINE} "
              f"to {end_ns / 1e9:g} s; screenshot {_describe(picture)} ({shot}); load average "
              f"{_load()}")


# The test's own rules, without a browser -------------------------------------------------------

def _encode(*fields: tuple[int, int | bytes | str]) -> bytes:
    """A protobuf message of (field number, value): int as varint, str/bytes length-delimited."""

    def varint(value: int) -> bytes:
        out = bytearray()
        while True:
            out.append((value & 0x7F) | (0x80 if value > 0x7F else 0))
            value >>= 7
            if not value:
                return bytes(out)

    out = b""
    for number, value in fields:
        if isinstance(value, int):
            out += varint(number << 3) + varint(value)
        else:
            data = value.encode() if isinstance(value, str) else value
            out += varint(number << 3 | 2) + varint(len(data)) + data
    return out


def test_the_viewer_state_is_read_from_its_protobuf() -> None:
    def timeline(name: str, end: int | None) -> bytes:
        span = () if end is None else ((3, _encode((1, 0), (2, end))),)
        return _encode((1, _encode((1, name))), (2, 2), *span)

    state = ViewerState.parse(_encode(
        (1, "about:recording?app_id=iwm-bench"),
        (3, _encode((1, "Recording:iwm-bench:abc"), (2, timeline("bench_time", 3_200_000_000)),
                    (2, timeline("log_time", None)), (4, "about:recording"), (5, 3))),
        (3, _encode((1, "Recording:other:def"), (2, timeline("bench_time", 9_000_000_000)))),
        (5, _encode((1, "id-1"), (2, "TimeSeries"), (3, "Speed (rad/s)"), (4, "/"), (5, 1))),
        (5, _encode((3, "Events"), (6, _encode((1, "error"), (2, "no such entity"))))),
        (6, "0.41.0"),
    ))
    assert state.recordings["Recording:iwm-bench:abc"] == {"bench_time": 3_200_000_000,
                                                           "log_time": None}
    assert state.recording_end("iwm-bench", "bench_time") == 3_200_000_000
    assert state.recording_end("iwm-bench", "log_time") is None
    assert state.recording_end("iwm", "bench_time") is None
    assert state.views == {"Speed (rad/s)": [], "Events": ["error: no such entity"]}


def test_a_blank_or_loading_page_is_not_a_picture() -> None:
    rng = np.random.default_rng(0)
    assert not shows_something(None)
    assert not shows_something(np.full((900, 1600, 3), 13.0))
    loading = np.full((900, 1600, 3), (13.0, 16.0, 17.0))  # index.html's dark ground
    loading[:44] = 20.0  # its header bar
    loading[440:470, 680:920] = rng.integers(13, 256, (30, 240, 1))  # grey anti-aliased text
    assert not shows_something(loading)
    assert shows_something(rng.integers(0, 256, (900, 1600, 3)).astype(np.float64))


def test_only_errors_about_our_data_count() -> None:
    def entry(message: str, level: str = "SEVERE") -> dict[str, Any]:
        return {"level": level, "message": message}

    offline = [
        entry("https://fonts.googleapis.com/css2 - Failed to load resource: "
              "net::ERR_NAME_NOT_RESOLVED"),
        entry("https://tel.rerun.io/api/pog - Failed to load resource: "
              "net::ERR_NAME_NOT_RESOLVED"),
        entry("http://127.0.0.1:4/re_viewer.js 1291:24 TypeError: Failed to fetch\n at ..."),
        entry("http://127.0.0.1:4/favicon.ico - Failed to load resource: 404"),
        entry('http://127.0.0.1:4/re_viewer.js " WARN something"', "WARNING"),
    ]
    assert our_errors(offline) == []
    ours = [
        entry("http://127.0.0.1:9/rerun.sdk_comms.v1alpha1.MessageProxyService/ReadMessages - "
              "Failed to load resource: net::ERR_CONNECTION_REFUSED"),
        entry('http://127.0.0.1:4/re_viewer.js 4000:24 " ERROR re_viewer: bad data"'),
    ]
    extra_fetch = entry("http://127.0.0.1:4/re_viewer.js 1291:24 TypeError: Failed to fetch")
    assert our_errors([*offline, *ours, extra_fetch]) == [*(e["message"] for e in ours),
                                                          extra_fetch["message"]]
