"""The whole configuration tree. Every file (motor, vehicle, bench, protocol) is a subset of it."""

from __future__ import annotations

from bench.config.instruments import InstrumentSpec
from bench.config.sections import (
    BenchSection,
    CanSection,
    CatalogueSection,
    LimitsSection,
    ProtocolSection,
    Rs485Section,
)
from sim.faults import FaultSpec
from sim.parameters import (
    BrakeParameters,
    ControlParameters,
    InverterParameters,
    MechanicsParameters,
    MotorParameters,
    RippleParameters,
    Section,
    SensorParameters,
)
from sim.vehicle import VehicleParameters


class Config(Section):
    """A validated configuration. Tables a file does not give take their documented defaults;
    ``motor``, ``vehicle``, ``bench`` and ``protocol`` are absent unless some file gives them."""

    motor: MotorParameters | None = None
    inverter: InverterParameters = InverterParameters()
    control: ControlParameters = ControlParameters()
    ripple: RippleParameters = RippleParameters()
    mechanics: MechanicsParameters = MechanicsParameters()
    brake: BrakeParameters = BrakeParameters()
    sensor: SensorParameters = SensorParameters()
    vehicle: VehicleParameters | None = None
    bench: BenchSection | None = None
    rs485: Rs485Section = Rs485Section()
    can: CanSection = CanSection()
    limits: LimitsSection = LimitsSection()
    protocol: ProtocolSection | None = None
    catalogue: CatalogueSection = CatalogueSection()
    faults: tuple[FaultSpec, ...] = ()  # [[faults]]: injected faults (sim.faults)
    instruments: tuple[InstrumentSpec, ...] = ()  # [[instruments]]: extra instruments


# The physics tables of a config (the ``sim.parameters`` sections the world is built from), in
# file order; [sensor] is the torque sensor's physics (``sim.parameters.SensorParameters``).
PHYSICS_TABLES: tuple[str, ...] = ("motor", "inverter", "control", "ripple", "mechanics",
                                   "brake", "sensor")
SENSOR_TABLE = "sensor"
