"""Contact types -- collision, push, lean, nothing -- from the robot's perception, on unseen rooms
and presses.

    python benchmarks/contact_types.py            # about 15 min on 2 CPU cores
    python benchmarks/contact_types.py --quick    # about 2 min

Writes ``results/contact_types.json``; :mod:`canny_twin.studies.contact_types` is the study
(``--help`` lists every option).
"""

from canny_twin.studies.contact_types import main

if __name__ == "__main__":
    main()
