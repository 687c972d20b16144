"""The world the formations fly in: the :class:`World` contract and sphere obstacles."""

from uavform.world.contract import Frame, World
from uavform.world.spheres import Spheres

__all__ = ["Frame", "Spheres", "World"]
