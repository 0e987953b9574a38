"""Scale-out on Ray against the local pool: examples/s, the same bytes, a killed worker.

    pip install 'canny-twin[ray]'        # run.sh's lock already holds Ray
    python benchmarks/scale_out.py       # about 9 min on 2 CPU cores

Writes ``results/scale_out.json``; :mod:`canny_twin.studies.scale_out` is the measurement.
"""

from canny_twin.studies.scale_out import main

if __name__ == "__main__":
    main()
