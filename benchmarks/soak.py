"""Soak test: every environment under uniform, corner, sign-flip, spinning and huge-magnitude
drivers for a million steps in all.

    python benchmarks/soak.py                        # 1e6 steps, about 15 min on 2 CPU cores
    python benchmarks/soak.py --steps 30000 --workers 1

Writes ``results/soak.json``; :mod:`canny_twin.studies.soak` is the measurement (``--help``).
"""

from canny_twin.studies.soak import main

if __name__ == "__main__":
    main()
