"""Benchmarks: ``graspcycle bench NAME`` runs ``bench/NAME.py`` and writes ``bench/results/NAME.json``."""
