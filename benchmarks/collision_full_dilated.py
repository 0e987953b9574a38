"""Thesis-sized Table 4.1 (all four methods) and navigation.

    python benchmarks/collision_full_dilated.py                 # about 80 min on 2 CPU cores
    python benchmarks/collision_full_dilated.py --no-baselines  # the dilated FCN only
    python benchmarks/collision_full_dilated.py --near-miss 0.05 0.10 --free-heading random
    python benchmarks/collision_full_dilated.py --ship          # and publish to models/

Writes ``results/collision_full_dilated.json`` (``collision_full_<variant>.json`` for the twin's
examples). The pipeline is :mod:`canny_twin.studies.collision_full` (``--help`` lists every
option).
"""

from canny_twin.studies.collision_full import main

if __name__ == "__main__":
    main()
