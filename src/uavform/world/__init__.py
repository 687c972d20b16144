"""The world the formations fly in: the :class:`World` contract, sphere obstacles (the paper's
world) and obstacles of every shape."""

from uavform.world.contract import Frame, World
from uavform.world.shapes import Shapes, builtin_world
from uavform.world.spheres import Spheres

__all__ = ["Frame", "Shapes", "Spheres", "World", "builtin_world"]
