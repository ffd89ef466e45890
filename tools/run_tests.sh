#!/usr/bin/env bash
# The whole test suite: bootstrap (idempotent), then lint and every test of every package.
# Extra arguments go to pytest (e.g. -k fourier, -m "not slow").
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$ROOT/tools/bootstrap.sh"
# shellcheck disable=SC1091
. "$ROOT/env.sh"
cd "$ROOT"
# Lint (ruff: pyflakes, pycodestyle, import order, pep257) runs as tests/test_lint.py.
exec python -m pytest "$@"
