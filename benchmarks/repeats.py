"""Each chapter's headline figure over training seeds: mean and spread.

    python benchmarks/repeats.py --seeds 3                # about 10 min on 2 CPU cores
    python benchmarks/repeats.py --seeds 10 --backend ray --address auto

Writes ``results/repeats.json``; :mod:`canny_twin.studies.repeats` is the measurement.
"""

from canny_twin.studies.repeats import main

if __name__ == "__main__":
    main()
