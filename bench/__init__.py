"""The bench application: protocols, control loop, clocks, safety, recording, analysis, CLI."""

import sys as _sys

__version__ = "0.1.0"

# python-can's ``import can`` imports asammdf when it is installed (for its own MF4 logger,
# which the bench never uses): 0.5 s of CPU in every process that talks CAN, measured on the
# 2-core machine. Kept out while python-can loads; ``import asammdf`` works as usual afterwards
# (the catalogue's MDF4 export).
if "can" not in _sys.modules and "asammdf" not in _sys.modules:
    _sys.modules["asammdf"] = None  # type: ignore[assignment]
    try:
        import can as _can  # noqa: F401
    except ImportError:
        pass
    finally:
        del _sys.modules["asammdf"]
