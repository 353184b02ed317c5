"""Benchmarks: generated C vs CasADi vs a plain numpy reference, written to ``out/bench.json``."""
