"""Where a live view goes: ``spawn`` (native viewer), ``serve`` (web viewer on 127.0.0.1) or
``save:FILE.rrd``; ``auto`` picks spawn when a display exists, serve otherwise."""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal
from urllib.parse import quote

from bench.child_process import die_with_parent
from bench.errors import BenchError

if TYPE_CHECKING:
    from bench.recording.rerun_sink import RerunSink

APPLICATION_ID = "iwm-bench"
LOCALHOST = "127.0.0.1"
SERVER_START_TIMEOUT_S = 15.0

ViewKind = Literal["spawn", "serve", "save"]


class ViewError(BenchError):
    """The live view cannot be opened: bad target, viewer binary missing, server not up (exit 3)."""


@dataclass(frozen=True)
class ViewTarget:
    """A parsed ``--view`` value."""

    kind: ViewKind
    path: Path | None = None

    @classmethod
    def parse(cls, text: str) -> ViewTarget:
        """``auto`` | ``spawn`` | ``serve`` | ``save:FILE.rrd``; raises ``ValueError``."""
        if text == "auto":
            return cls("spawn" if display_available() else "serve")
        if text in ("spawn", "serve"):
            return cls(text)  # type: ignore[arg-type]
        if text.startswith("save:") and text[5:]:
            return cls("save", Path(text[5:]))
        raise ValueError(f"{text!r} is not one of spawn, serve, save:FILE.rrd")


def display_available() -> bool:
    """True when a native viewer window can open (macOS, Windows, or X11/Wayland set)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_executable() -> Path:
    """The Rerun viewer binary shipped with rerun-sdk (no PATH lookup needed)."""
    import rerun_cli

    name = "rerun.exe" if sys.platform == "win32" else "rerun"
    path = Path(rerun_cli.__file__).parent / name
    if not path.exists():
        raise ViewError(f"{path}: the Rerun viewer binary is missing from rerun-sdk")
    return path


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((LOCALHOST, 0))
        return int(probe.getsockname()[1])


def _check_writable(path: Path) -> None:
    """Create ``path``'s directory and open the file for writing (removed again when new), so an
    unwritable target fails with our one line before Rerun buffers anything."""
    existed = path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise ViewError(f"{path}: cannot write Rerun recording: {exc.strerror}") from None
    if not existed:
        path.unlink(missing_ok=True)


class _HoldStopped(Exception):
    """SIGTERM arrived while a served view was held."""


def _raise_hold_stopped(signum: int, frame: object) -> None:
    raise _HoldStopped


@contextlib.contextmanager
def _sigterm_stops_hold() -> Iterator[None]:
    """While held, SIGTERM ends the hold like Ctrl-C; the previous handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be set from the main thread
        return
    previous = signal.signal(signal.SIGTERM, _raise_hold_stopped)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _stop(process: subprocess.Popen[bytes]) -> None:
    """Terminate ``process`` (kill after 5 s) and reap it; nothing when it already ended."""
    if process.poll() is not None:
        return
    process.terminate()
    try:
        process.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def _wait_for_port(port: int, process: subprocess.Popen[bytes], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise ViewError(f"rerun web viewer exited at start (code {process.returncode})")
        try:
            with socket.create_connection((LOCALHOST, port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise ViewError(f"rerun web viewer: no server on {LOCALHOST}:{port} after {timeout_s:.0f} s")


class LiveView:
    """An open Rerun stream for one target; ``sink`` feeds a Recorder, ``close`` ends it."""

    def __init__(
        self, target: ViewTarget, *, replay: bool = False, recording_id: str | None = None,
        sweep: bool = False,
    ) -> None:
        import rerun as rr  # loaded only when a view is opened

        from bench.viewer.blueprint import bench_blueprint

        self.target = target
        self.url: str | None = None
        self._server: subprocess.Popen[bytes] | None = None
        if target.kind == "save":
            assert target.path is not None
            _check_writable(target.path)
        recording_id = recording_id or str(uuid.uuid4())
        self.stream = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
        blueprint = bench_blueprint(replay=replay, sweep=sweep)
        if target.kind == "save":
            assert target.path is not None
            try:
                self.stream.save(target.path, default_blueprint=blueprint)
            except (OSError, RuntimeError) as exc:
                raise ViewError(f"{target.path}: cannot write Rerun recording: {exc}") from exc
        elif target.kind == "spawn":
            rr.spawn(
                port=_free_port(),
                executable_path=str(viewer_executable()),
                default_blueprint=blueprint,
                recording=self.stream,
            )
        else:
            self._serve(blueprint)

    def _serve(self, blueprint: object) -> None:
        grpc_port, web_port = _free_port(), _free_port()
        command = [
            str(viewer_executable()), "--serve-web", "--bind", LOCALHOST,
            "--port", str(grpc_port), "--web-viewer-port", str(web_port),
        ]
        self._server = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL, preexec_fn=die_with_parent(),
        )
        atexit.register(self._stop_server)  # whatever way the interpreter exits
        try:
            _wait_for_port(grpc_port, self._server, SERVER_START_TIMEOUT_S)
            _wait_for_port(web_port, self._server, SERVER_START_TIMEOUT_S)
        except ViewError:
            self.close()
            raise
        grpc_url = f"rerun+http://{LOCALHOST}:{grpc_port}/proxy"
        self.stream.connect_grpc(grpc_url, default_blueprint=blueprint)  # type: ignore[arg-type]
        self.url = f"http://{LOCALHOST}:{web_port}/?url={quote(grpc_url, safe='')}"

    def sink(self, start_time_ns: int = 0, max_backlog: int | None = None) -> RerunSink:
        """A Recorder sink on this view's stream."""
        import bench.instruments  # noqa: F401  (the roster names its topics' series sources)
        from bench.recording.rerun_sink import RerunSink

        return RerunSink(self.stream, start_time_ns, max_backlog)

    def hold(self) -> None:
        """For ``serve``: keep the web viewer up until Ctrl-C or SIGTERM (or the server exits)."""
        if self._server is None:
            return
        with contextlib.suppress(KeyboardInterrupt, _HoldStopped), _sigterm_stops_hold():
            self._server.wait()

    def close(self) -> None:
        """Flush and disconnect the stream; stop the web viewer this view started."""
        try:
            self.stream.flush(timeout_sec=10.0)
            self.stream.disconnect()
        finally:
            self._stop_server()
            atexit.unregister(self._stop_server)

    def _stop_server(self) -> None:
        if self._server is not None:
            _stop(self._server)


@contextlib.contextmanager
def live_view(
    target: ViewTarget | None,
    *,
    replay: bool = False,
    announce: Callable[[str], None] = print,
    hold: bool = True,
    sweep: bool = False,
) -> Iterator[LiveView | None]:
    """Open ``target`` (``None``: no view) for the duration of a run.

    Announces the web viewer's URL (serve) or the .rrd path (save); after the block, a served
    view stays up until Ctrl-C when ``hold`` is set, then everything is closed.
    """
    if target is None:
        yield None
        return
    view = LiveView(target, replay=replay, sweep=sweep)
    if view.url is not None:
        announce(f"rerun web viewer: {view.url}")
    try:
        yield view
        if hold and view.url is not None:
            announce("serving the view on 127.0.0.1; press Ctrl-C to stop")
            view.hold()
    finally:
        view.close()
        if target.kind == "save":
            announce(f"rerun recording: {target.path}")
