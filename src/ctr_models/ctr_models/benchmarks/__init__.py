"""Benchmark suites of ``ctr-models bench``: each module exposes ``run(args) -> int``."""
from __future__ import annotations

from ctr_models.tubeset import TubeSet, TubeSetError, load_tubeset


def suite_tubeset(args) -> TubeSet | None:
    """Load the suite's tube set (``args.tubes``); print the error and return None if bad."""
    try:
        return load_tubeset(args.tubes)
    except TubeSetError as error:
        print(f'ctr-models bench: error: {error}')
        return None
