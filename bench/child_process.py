"""Child processes that never outlive the process that started them (Linux)."""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable

_PR_SET_PDEATHSIG = 1


def _prctl() -> Callable[..., int] | None:
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


def exit_with_parent(signal_number: int = signal.SIGTERM) -> bool:
    """Ask the kernel for ``signal_number`` in *this* process when its parent (the thread that
    started it) dies, SIGKILL included: for a process started by code we do not own (a
    ``multiprocessing`` fork server), which calls this itself. False where there is no
    ``prctl``. Not inherited by this process's own children."""
    prctl = _prctl()
    return prctl is not None and prctl(_PR_SET_PDEATHSIG, signal_number) == 0


def die_with_parent(
        signal_number: int = signal.SIGTERM) -> Callable[[], None] | None:
    """A ``preexec_fn`` asking the kernel for ``signal_number`` (SIGTERM: the child may stop
    in order) when the parent dies (SIGKILL included),
    and exiting at once when it already has; None where there is no ``prctl``.

    The kernel's "parent" is the starting *thread*: start such a child from a thread that lives
    as long as the child should. The function only calls ``prctl`` and ``getppid`` (no locks),
    so it is safe in a process with threads.
    """
    prctl = _prctl()
    if prctl is None:
        return None
    parent = os.getpid()

    def preexec() -> None:
        prctl(_PR_SET_PDEATHSIG, signal_number)
        if os.getppid() != parent:  # the parent died before the request: no signal will come
            os._exit(1)

    return preexec
