"""Dataset formats, generators, manifests and verified loaders: the force sets of Table 3.1, the
collision examples of chapter 4, the study's passing demonstrations, the shipped models. Imports
the robot, the scenes and the environments (the generators drive them)."""
