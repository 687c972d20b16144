"""Vehicle models: the :class:`Vehicle` contract and the paper's point mass."""

from uavform.vehicles.contract import Vehicle, VehicleStep
from uavform.vehicles.point_mass import LaggedPointMass, PointMass

__all__ = ["LaggedPointMass", "PointMass", "Vehicle", "VehicleStep"]
