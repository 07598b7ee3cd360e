"""One run of a protocol on a bench: the tick loop and its parts, behind one public face.

- ``Runner(protocol, backend, clock, recorder, plan)``: the loop (``_runner``); ``run()``
  always ends with the safe sequence and a finished recording, and returns a ``RunResult``
  (``_result``). It installs no signal handler: a ``StopSource`` (``_stop``) given by the
  caller is polled once a tick, so it runs on any thread.
- ``RunPlan`` (``_plan``): the loop's settings (limits, host PI, poll plan, bus budget,
  heartbeats, sample rate, the ``[[instruments]]``), built once by the application layer.
- ``InstrumentPoller`` (``_polling``): reads the instruments into the supervisor's
  ``Readings``, counts what fails; ``RunRecord`` (``_record``): one method per topic.
- ``Supervisor``, ``preflight``, ``run_safe_sequence`` (``_supervisor``): limits, freshness and
  the safe sequence; ``BenchSafeTarget`` (``_safe_target``): the bench as the sequence commands
  it; ``SampleStream`` (``_sample_stream``): the sensor's high-rate buffer; ``TorquePi``
  (``_control``): the host torque loop.
"""

from bench.errors import Trip
from bench.run._control import PiStep, TorquePi, TorqueToCurrent, linear_brake_curve, torque_pi
from bench.run._plan import RunPlan
from bench.run._polling import InstrumentPoller, Latest, SensorValues
from bench.run._record import RunRecord
from bench.run._result import RunResult
from bench.run._runner import Progress, Runner
from bench.run._safe_target import BenchSafeTarget, LoopState
from bench.run._sample_stream import SampleStream
from bench.run._stop import StopFlag, StopSource
from bench.run._supervisor import (
    PLAUSIBILITY,
    VIRTUAL_WALL_FACTOR,
    Readings,
    SafeSequenceResult,
    SafeStepResult,
    SafeTarget,
    Supervisor,
    preflight,
    recording_trip,
    run_safe_sequence,
    unconfirmed_warning,
)

__all__ = [
    "PLAUSIBILITY", "VIRTUAL_WALL_FACTOR", "BenchSafeTarget", "InstrumentPoller",
    "Latest", "LoopState", "PiStep", "Progress", "Readings", "RunPlan", "RunRecord", "RunResult",
    "Runner", "SafeSequenceResult", "SafeStepResult", "SafeTarget", "SampleStream",
    "SensorValues", "StopFlag", "StopSource", "Supervisor", "TorquePi", "TorqueToCurrent", "Trip",
    "linear_brake_curve", "preflight", "recording_trip", "run_safe_sequence", "torque_pi",
    "unconfirmed_warning",
]
