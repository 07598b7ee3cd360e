"""``bench fit``: a model of the motor, the shaft and the brake identified from recorded runs.

``identify(paths)`` reads ``coast-down``, ``brake-map`` and ``step-load`` recordings and returns
every estimate with its 95 % confidence interval (``bench.fit.identify``); ``fitted_preset``
turns them into a motor + brake config ``bench check``, ``bench sim`` and the simulated bench
accept (``bench.fit.preset``). docs/fit.md.
"""

from bench.fit.estimate import Estimate
from bench.fit.identify import FitResult, identify
from bench.fit.pipeline import Fitted, fit
from bench.fit.preset import fitted_preset

__all__ = ["Estimate", "FitResult", "Fitted", "fit", "fitted_preset", "identify"]
