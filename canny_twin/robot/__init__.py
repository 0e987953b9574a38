"""The robot: constants, the MJCF model (MjSpec), mount, floors, shell geometry, kinematics,
sensors and the 50 Hz twin. Imports only the base utilities (``canny_twin.gl``,
``canny_twin.provenance``, ``canny_twin.cli_args``)."""
