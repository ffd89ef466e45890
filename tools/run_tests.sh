#!/usr/bin/env bash
# The whole test suite: bootstrap (idempotent), lint, then every test of every package.
# Extra arguments go to pytest (e.g. -k fourier, -m "not slow").
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$ROOT/tools/bootstrap.sh"
# shellcheck disable=SC1091
. "$ROOT/env.sh"
cd "$ROOT"
echo "[tests] ruff check (pyflakes, pycodestyle, isort, pep257)"
ruff check src tests tools
echo "[tests] pytest"
exec python -m pytest "$@"
