"""What the local workers' fork server imports and warms once (:mod:`bench.study.launch`):
every worker is a fork of it, so none imports distributed, numpy, scipy, numba and the
simulation again, or loads the compiled kernels again.

Nothing here starts a thread: the server must be single-threaded when it forks (pyarrow, whose
allocator starts one, is the command's, not a worker's). The server ends with the command
(SIGTERM when it dies, even mid-import): its workers have their own watch (Dask's pipe from the
nanny).
"""

from __future__ import annotations

import contextlib
import gc

from bench.child_process import exit_with_parent


def _preload() -> None:
    """The imports, then the kernels of the default configuration (a study's own types are
    the same)."""
    import distributed.nanny  # noqa: F401  (the worker process side of Dask, and the worker)

    from bench.config import load_config
    from bench.study import points
    from bench.study.spec import DEFAULT_CONFIGS

    with contextlib.suppress(Exception):  # a worker then warms itself (points.warm_up)
        points.warm_kernels(load_config(DEFAULT_CONFIGS).config, vibration=True)
    gc.freeze()  # what is loaded now is for good: no collection in a worker touches (copies) it


exit_with_parent()  # first: the command may be gone before the imports are done
_preload()
