"""The ``graspcycle`` command: launcher, benchmarks and the user-facing CLI."""
