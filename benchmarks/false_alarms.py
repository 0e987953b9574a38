"""Collisions perceived without contact per motion type, raw reading against chapter 3's filters.

    python benchmarks/false_alarms.py                    # about 10 min on 2 CPU cores
    python benchmarks/false_alarms.py --episodes 6 --seconds 5

Writes ``results/false_alarms.json``; :mod:`canny_twin.studies.false_alarms` is the measurement
(``--help`` lists every option).
"""

from canny_twin.studies.false_alarms import main

if __name__ == "__main__":
    main()
