"""Vehicle models: the :class:`Vehicle` contract, the paper's point mass, the thrust-limited
model (and, in :mod:`uavform.vehicles.multirotor`, RotorPy quadrotors; docs/vehicles.md)."""

from uavform.vehicles.contract import Attitude, Vehicle, VehicleStep
from uavform.vehicles.point_mass import LaggedPointMass, PointMass
from uavform.vehicles.thrust_limited import ThrustLimited

__all__ = ["Attitude", "LaggedPointMass", "PointMass", "ThrustLimited", "Vehicle", "VehicleStep"]
