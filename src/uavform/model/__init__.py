"""The paper's terms as pure functions on batched arrays: frames, offsets, the flag, the
smoothing, the leader's speed, the three command terms and the speed clip.

Each takes the batch axis first and SI units (docs/model.md); a controller or vehicle of your
own may compose them.
"""

from uavform.model.escape import escape_term, limit_accel
from uavform.model.forces import (
    collision_term,
    exact_views,
    obstacle_potential,
    obstacle_term,
    tracking_term,
)
from uavform.model.formation import (
    block_offsets,
    restricted_space,
    smooth_offsets,
    target_offsets,
    v_offsets,
)
from uavform.model.geometry import clip_speed, leader_frame, min_pair_distance, offsets_to_world
from uavform.model.leader import centre_error, leader_speed

__all__ = [
    "block_offsets",
    "centre_error",
    "clip_speed",
    "collision_term",
    "escape_term",
    "exact_views",
    "leader_frame",
    "leader_speed",
    "limit_accel",
    "min_pair_distance",
    "obstacle_potential",
    "obstacle_term",
    "offsets_to_world",
    "restricted_space",
    "smooth_offsets",
    "target_offsets",
    "tracking_term",
    "v_offsets",
]
