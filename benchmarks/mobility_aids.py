"""The synthesised Mobility Aids dataset (thesis Sec. 2.4.1) and its labelling procedure.

    python benchmarks/mobility_aids.py --quick    # 96 frames, a few minutes on 2 CPU cores
    python benchmarks/mobility_aids.py            # the thesis' 17,118 frames (hours on a CPU)

Writes ``results/mobility_aids_dataset[_quick].json``; :mod:`canny_twin.studies.mobility_aids`
is the study (``--help`` lists every option).
"""

from canny_twin.studies.mobility_aids import main

if __name__ == "__main__":
    main()
