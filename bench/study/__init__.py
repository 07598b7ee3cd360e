"""Parameter studies on Dask (``bench study``): many points of a run kind over axes and seeds.

``spec`` reads and validates the study file, ``design`` makes its points, ``plan`` resolves each
point's configuration and key, ``points`` is what a worker runs, ``runner`` submits to Dask,
``store`` keeps the rows (resumable), ``report`` writes report.md; ``orchestrate`` ties them;
``launch`` starts the local workers with the command (``preload``: what their server imports).
Documented in docs/study.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from bench.study.orchestrate import StudyResult, default_out, read_results, run_study
    from bench.study.runner import ClusterOptions

__all__ = ["ClusterOptions", "StudyResult", "default_out", "read_results", "run_study"]


def __getattr__(name: str) -> Any:
    """The package's names, imported when first asked for: a worker imports
    ``bench.study.points`` without the command's side (pyarrow, the recorder, the report),
    and the command starts its workers' server before importing it (``bench.study.launch``)."""
    if name == "ClusterOptions":
        from bench.study.runner import ClusterOptions

        return ClusterOptions
    if name in __all__:
        from bench.study import orchestrate

        return getattr(orchestrate, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
