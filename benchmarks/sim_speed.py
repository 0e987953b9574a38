"""Simulation speed of the Canny twin, and what its 50 Hz control loop keeps of raw physics.

    python benchmarks/sim_speed.py [--quick] [--out results]

Writes ``results/sim_speed.json`` and ``results/sim_speed.png``. The measurement is
:mod:`canny_twin.studies.sim_speed` (``--help`` lists every option).
"""

from canny_twin.studies.sim_speed import main

if __name__ == "__main__":
    main()
