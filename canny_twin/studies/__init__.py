"""Each chapter's pipeline as functions (fit, evaluate, the thesis' metrics), over the learners,
the data, the environments, the scenes and the robot. So far: the interaction cycles of chapter 5
(:mod:`canny_twin.studies.social_navigation`)."""
