"""Thesis Sec. 3.5: the force filters on the CannyForce suite (Tables 3.2, 3.3, Fig. 3.8-3.10).

    python benchmarks/force_filters.py [--quick] [--seed 0] [--scale 1.0] [--ship]

Writes ``results/force_filters.json``, the plots ``results/force_filters_*.png`` and the rerun
replay of a vinyl-motion episode with every filter (``runs/force_filters/force.rrd``). The
pipeline is :mod:`canny_twin.studies.force_filters` (``--help`` lists every option); this script
hands it the replay writer, :func:`canny_twin.replay.force.write_force_replay`.
"""

import sys

from canny_twin.replay.force import write_force_replay
from canny_twin.studies.force_filters import main

if __name__ == "__main__":
    sys.exit(main(write_replay=write_force_replay))
