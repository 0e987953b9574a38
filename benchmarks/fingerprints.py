"""Behaviour fingerprints of this commit: what the same seeds produce, as sha256 prefixes.

    python benchmarks/fingerprints.py [envs] [irl] [force] [collision]

Run it on two commits and diff the output: a refactoring must not change a line. The checks
are :mod:`canny_twin.studies.fingerprints` (``--help`` lists them).
"""

from canny_twin.studies.fingerprints import main

if __name__ == "__main__":
    raise SystemExit(main())
