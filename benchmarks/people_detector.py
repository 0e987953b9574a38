"""Chapter 2's detector: Table 2.2, Fig. 2.6 and Fig. 2.8 on the synthesised Mobility Aids data.

    python benchmarks/people_detector.py --quick                  # a pipeline check on a CPU
    python benchmarks/people_detector.py --backbone resnet50 --modality depthjet   # a GPU's work

Needs torchvision (``bash run.sh vision``'s ``.venv-vision``). Writes
``results/people_detector_<backbone>_<modality>[_quick|_reduced].json``; the study is
:mod:`canny_twin.studies.people_detector` (``--help`` lists every option).
"""

from canny_twin.studies.people_detector import main

if __name__ == "__main__":
    main()
