"""What the local workers' fork server imports and warms once (:mod:`bench.study.launch`):
every worker is a fork of it, so none imports distributed, numpy, scipy, numba and the
simulation again, or loads the compiled kernels again.

Nothing here starts a thread: the server must be single-threaded when it forks (pyarrow, whose
allocator starts one, is the command's, not a worker's).
"""

from __future__ import annotations

import distributed.nanny
import distributed.worker  # noqa: F401

from bench.study import points


def _warm() -> None:
    """The kernels of the default configuration (a study's own types are the same)."""
    from bench.config import load_config
    from bench.study.spec import DEFAULT_CONFIGS

    try:
        points.warm_kernels(load_config(DEFAULT_CONFIGS).config, vibration=True)
    except Exception:
        return


_warm()
