"""Diagnostics behind chapter 4's modelling choices (the figures the README quotes).

    python benchmarks/collision_diagnostics.py                 # all but oracle and near_miss
    python benchmarks/collision_diagnostics.py --sections heading
    python benchmarks/collision_diagnostics.py --sections oracle  # trains two proxies
    python benchmarks/collision_diagnostics.py --sections near_miss  # trains four

Writes ``results/collision_diagnostics.json`` (sections not run keep their previous values).
The pipeline is :mod:`canny_twin.studies.collision_diagnostics` (``--help`` lists every option).
"""

from canny_twin.studies.collision_diagnostics import main

if __name__ == "__main__":
    main()
