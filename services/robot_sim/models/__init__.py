"""The ARMAR-IIIb MJCF model file and its generator."""
