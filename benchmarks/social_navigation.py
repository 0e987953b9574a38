"""Chapter 5: MaxEnt IRL of social navigation, the thesis' figures beside ours.

    python benchmarks/social_navigation.py [--quick] [--data PATH] [--out results]
    python benchmarks/social_navigation.py --sections real twin ppo

Writes ``results/social_navigation.json``, PNG plots and, for the ``twin`` section, a rerun
replay (``social_navigation_push.rrd``). The pipeline is
:mod:`canny_twin.studies.social_navigation` (``--help`` lists every option); this script hands it
the replay writer, :func:`canny_twin.replay.push.write_push_replay`.
"""

import sys

from canny_twin.replay.push import write_push_replay
from canny_twin.studies.social_navigation import main

if __name__ == "__main__":
    sys.exit(main(write_replay=write_push_replay))
