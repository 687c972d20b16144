"""The interactive replay page of a run (``replay.html``).

Contract: :func:`write_replay` writes one self-contained HTML file — plotly.js and the page's
script inlined, the run embedded as JSON, no request to any network — that replays the run
with play / pause / speed / time slider, a 3-D and a top view, the formation mode and the live
minimum separation and clearance. :func:`replay_data` is what the page carries (decimated
within :class:`ReplayLimits`); :func:`render_replay` the page as a string. See docs/replay.md.
"""

from uavform.replay.data import ReplayLimits, frame_indices, replay_data, uav_subset
from uavform.replay.page import REPLAY_FILE, ReplayError, render_replay, write_replay

__all__ = [
    "REPLAY_FILE",
    "ReplayError",
    "ReplayLimits",
    "frame_indices",
    "render_replay",
    "replay_data",
    "uav_subset",
    "write_replay",
]
