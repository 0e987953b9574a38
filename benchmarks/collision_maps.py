"""Chapter 4: collision maps from collision events (Table 4.1, Figs. 4.5, 4.6, 4.8).

    python benchmarks/collision_maps.py --quick     # a few minutes on 2 CPU cores
    python benchmarks/collision_maps.py             # thesis-sized: 200k examples, 10 epochs

Writes ``results/collision_maps.json`` (``collision_maps_twin.json`` with ``--recipe twin``),
PNGs and a rerun replay of one test room (``runs/collision_maps/room.rrd``). The pipeline is
:mod:`canny_twin.studies.collision_maps` (``--help`` lists every option); this script hands it
the replay writer, :func:`canny_twin.replay.collision.write_collision_replay`.
"""

import sys

from canny_twin.replay.collision import write_collision_replay
from canny_twin.studies.collision_maps import main

if __name__ == "__main__":
    main(write_replay=write_collision_replay)
    sys.exit(0)
