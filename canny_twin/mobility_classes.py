"""The five mobility-aids classes of thesis chapter 2 (Sec. 2.4.1), in one place.

The order is the class index everywhere: the scenes' people, the dataset's category ids
(index + 1, COCO counts from 1), the detector's outputs and the tracker's HMM states (with the
background as a sixth state).
"""

from __future__ import annotations

CLASSES = ("pedestrian", "wheelchair", "push_wheelchair", "crutches", "walking_frame")
CLASS_TITLES = {
    "pedestrian": "pedestrian",
    "wheelchair": "person in a wheelchair",
    "push_wheelchair": "person pushing a person in a wheelchair",
    "crutches": "person using crutches",
    "walking_frame": "person using a walking frame",
}
