"""The ``bench`` script's end (``bench.cli.entry``): the process ends without the interpreter's
teardown, but only after what a normal exit does for the world outside: other threads joined,
atexit handlers run, standard streams flushed, the command's exit code kept."""

from __future__ import annotations

import subprocess
import sys

ENTRY = """
import atexit, sys, threading, time
atexit.register(lambda: print("atexit handler ran"))
def late():
    time.sleep(0.3)
    print("thread finished")
threading.Thread(target=late).start()
print("buffered line", end="")  # no newline: only a flush writes it to the pipe
sys.argv = ["bench", *sys.argv[1:]]
from bench.cli import entry
entry()
"""


def _entry(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", ENTRY, *args], capture_output=True, text=True,
                          timeout=60)


def test_threads_atexit_and_streams_are_done_before_the_process_ends() -> None:
    done = _entry("--version")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("buffered linebench, version"), lines
    assert lines[1:] == ["thread finished", "atexit handler ran"], lines


def test_the_commands_exit_code_is_the_process_exit_code() -> None:
    done = _entry("no-such-command")
    assert done.returncode == 2
    assert "No such command 'no-such-command'" in done.stderr
    assert "atexit handler ran" in done.stdout


def test_under_a_profiler_the_usual_exit_lets_it_write_its_results(tmp_path) -> None:
    stats = tmp_path / "bench.prof"
    done = subprocess.run([sys.executable, "-m", "cProfile", "-o", str(stats), "-m", "bench",
                           "--version"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert stats.stat().st_size > 0
