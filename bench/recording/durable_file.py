"""The recording's file, kept consistent when the storage fails under it.

- **Commit and roll back.** Every ``flush`` (the MCAP writer flushes after each complete chunk)
  marks a commit point; after a failed write ``rollback`` truncates the file to the last one, so
  what was written before a fault is a clean MCAP prefix the reader recovers.
- **A reserve for the end.** After each commit ``reserve`` preallocates space past the end of
  the file without changing its size (Linux ``fallocate(FALLOC_FL_KEEP_SIZE)``), enough for
  the events of the safe sequence, the status record and the summary. A file system that fills
  up is then noticed by ``reserve`` (``ENOSPC``) while the end still fits. Where the call is not
  available (another OS, a file system without it) there is no reserve: a full disk is then
  noticed by the failing write, and the end is written only if it still fits.
- **A vanished file.** ``unlinked`` says the file was removed (its directory deleted under
  the run); ``salvage`` copies what the open file holds back to its path.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
from pathlib import Path
from typing import Any

_FALLOC_FL_KEEP_SIZE = 1
_NO_FALLOCATE = {errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL, errno.ENOTSUP}


def _fallocate() -> Any:
    """libc's ``fallocate`` (Linux), or None. The process's own symbols (``CDLL(None)``) hold
    libc's: ``ctypes.util.find_library`` would run ``ldconfig -p`` in every command."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        function = libc.fallocate
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64]
    function.restype = ctypes.c_int
    return function


_FALLOCATE = _fallocate()


class DurableFile:
    """A binary file written through one descriptor (read-write, unbuffered), with commit
    points, a preallocated reserve and a check that it is still linked to its path."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        self._position = 0
        self.committed = 0
        self.reserved = 0  # bytes preallocated past the end of the file
        self._can_reserve = _FALLOCATE is not None

    # -- the stream interface the MCAP writer uses -------------------------------------------

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        done = 0
        while done < len(view):
            done += os.write(self._fd, view[done:])  # OSError on a full disk, a failing device
        self._position += done
        return done

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        """A commit point: everything written so far is complete records."""
        self.committed = self._position

    def close(self) -> None:
        if self._fd < 0:
            return
        with contextlib.suppress(OSError):  # give back a reserve beyond the end
            if self.reserved:
                os.ftruncate(self._fd, self._position)
        os.close(self._fd)
        self._fd = -1

    # -- storage faults -----------------------------------------------------------------------

    def rollback(self) -> None:
        """Cut the file back to the last commit point (a torn record is never left behind)."""
        with contextlib.suppress(OSError):
            os.ftruncate(self._fd, self.committed)
            os.lseek(self._fd, self.committed, os.SEEK_SET)
        self._position = self.committed

    def reserve(self, size: int) -> None:
        """Preallocate ``size`` bytes past the end; OSError (ENOSPC) when they are not there."""
        if not self._can_reserve or size <= 0:
            return
        result = _FALLOCATE(self._fd, _FALLOC_FL_KEEP_SIZE, self._position, size)
        if result != 0:
            code = ctypes.get_errno()
            if code in _NO_FALLOCATE:
                self._can_reserve = False  # this file system has no such call: no reserve
                return
            raise OSError(code, os.strerror(code))
        self.reserved = size

    @property
    def unlinked(self) -> bool:
        """True once the file has no name left (removed, or its directory deleted)."""
        try:
            return os.fstat(self._fd).st_nlink == 0
        except OSError:
            return True

    def salvage(self) -> None:
        """Copy the open (unlinked) file's content back to its path, creating the directory
        again; OSError when that is not possible."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        partial = self.path.with_name(self.path.name + ".partial")
        with partial.open("wb") as target:
            offset = 0
            while offset < self._position:
                data = os.pread(self._fd, min(1 << 20, self._position - offset), offset)
                if not data:
                    break
                target.write(data)
                offset += len(data)
        os.replace(partial, self.path)


def storage_fault_text(exc: BaseException, path: Path) -> str:
    """One line (no prefix) naming a storage fault: ``no space left on device``, ``the run
    directory is gone``, or the OS's own words."""
    code = getattr(exc, "errno", None)
    if code == errno.ENOSPC:
        return "no space left on device"
    if code == errno.EDQUOT:
        return "disk quota exceeded"
    if code in (errno.ENOENT, errno.ESTALE):
        return gone_text(path)
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror[0].lower() + exc.strerror[1:]
    return f"{type(exc).__name__}: {exc}"


def gone_text(path: Path) -> str:
    if not path.parent.exists():
        return "the run directory is gone"
    return "the recording file was removed"
