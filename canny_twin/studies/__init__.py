"""Each chapter's pipeline as functions (fit, evaluate, the thesis' metrics), over the learners,
the data, the environments, the scenes and the robot. ``benchmarks/*.py`` are thin scripts over
these and ``canny-twin reproduce`` calls the same functions.

* :mod:`~canny_twin.studies.sim_speed`: simulation speed and the control loop's overhead;
* :mod:`~canny_twin.studies.force_filters`: chapter 3, fitting and evaluating the force filters;
* :mod:`~canny_twin.studies.collision_maps`: chapter 4, training, segmentation, the AP metric and
  navigation; :mod:`~canny_twin.studies.collision_full` (its thesis-sized run) and
  :mod:`~canny_twin.studies.collision_diagnostics`;
* :mod:`~canny_twin.studies.interaction`: chapter 5's interaction cycles with IRL;
  :mod:`~canny_twin.studies.social_navigation`: chapter 5's benchmark (real demonstrations,
  simulated participants, PPO).

A study writes no replay itself (replays are a layer above): a study that records one takes the
writer as ``write_replay`` from its caller.
"""
