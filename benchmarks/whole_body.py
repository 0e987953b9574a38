"""Whole-body contact perception in the loop: the TDNN's filtered forces against the raw reading.

    python benchmarks/whole_body.py            # about 40 min on 2 CPU cores
    python benchmarks/whole_body.py --quick    # a few minutes

Writes ``results/whole_body.json``; :mod:`canny_twin.studies.whole_body` is the measurement
(``--help`` lists every option).
"""

from canny_twin.studies.whole_body import main

if __name__ == "__main__":
    main()
