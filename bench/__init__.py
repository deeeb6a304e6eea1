"""Benchmarks of fourpin: each ``bench/bench_<name>.py`` prints one JSON object.

``python -m bench`` runs them all and prints one JSON object keyed by name.
"""
