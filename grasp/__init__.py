"""The science of graspcycle as pure functions (numpy, scipy, scikit-learn): no I/O."""
