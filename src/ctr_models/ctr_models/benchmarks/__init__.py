"""Benchmark suites of ``ctr-models bench``: each module exposes ``run(args) -> int``."""
