"""Rerun recordings (``.rrd``) of episodes, maps and studies: the recorder
(:mod:`canny_twin.replay.recorder`), the demo episode (:mod:`canny_twin.replay.demo`) and the
force, collision and push replays. The top layer: it may import every layer below.

Until the next release ``from canny_twin.replay import ReplayRecorder`` (the recorder's old
path) still works, with a ``DeprecationWarning``.
"""

from canny_twin._moved import forward_attributes

__getattr__ = forward_attributes(
    "canny_twin.replay",
    "canny_twin.replay.recorder",
    except_names=("recorder", "demo", "force", "collision", "push"),
)
