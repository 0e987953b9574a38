"""The person guidance experiment of thesis Sec. 2.4.4 on ``CannyGuide-v0``.

    python benchmarks/guidance.py --quick    # 5 runs, 1 per class, a few minutes on 2 CPU cores
    python benchmarks/guidance.py            # the thesis' 20 runs, 4 per class

Writes ``results/guidance[_quick].json``; :mod:`canny_twin.studies.guidance` is the study.
"""

from canny_twin.studies.guidance import main

if __name__ == "__main__":
    main()
