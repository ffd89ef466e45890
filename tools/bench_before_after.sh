#!/usr/bin/env bash
# One benchmark run, two versions: `ctr-models bench --suite SUITE` of a base revision and
# of this tree, alternately (base, this, base, this ...), on the same machine and tube set,
# so that a speed-up is measured against its "before" under the same load.
#
#   tools/bench_before_after.sh BASE_REV [SUITE] [ROUNDS] [-- extra bench arguments]
#   tools/bench_before_after.sh fadac2a mechanics 2
#
# The base revision is checked out with `git worktree` into a temporary directory and
# imported first on PYTHONPATH (ctr_models only: the suites of ctr-models need nothing
# else); its numba kernels compile into that worktree's cache on the first round (the bench
# prints that time apart and leaves it out of its figures). The worktree is removed at exit.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BASE=${1:?usage: tools/bench_before_after.sh BASE_REV [SUITE] [ROUNDS] [-- bench args]}
SUITE=${2:-mechanics}
ROUNDS=${3:-2}
shift $(( $# < 3 ? $# : 3 ))
[[ ${1:-} == -- ]] && shift
cd "$ROOT"
# shellcheck disable=SC1091
. "$ROOT/env.sh"
base_sha=$(git rev-parse --short "$BASE")
head_sha=$(git rev-parse --short HEAD)
dirty=$(git status --porcelain -- src | head -1)
workdir=$(mktemp -d)
cleanup() { git worktree remove --force "$workdir/base" >/dev/null 2>&1 || true; rm -rf "$workdir"; }
trap cleanup EXIT
git worktree add --detach --quiet "$workdir/base" "$base_sha"
echo "base: $base_sha; this tree: $head_sha${dirty:+ plus uncommitted changes}; suite $SUITE, $ROUNDS rounds"
for round in $(seq 1 "$ROUNDS"); do
    for side in base this; do
        if [[ $side == base ]]; then
            path="$workdir/base/src/ctr_models${PYTHONPATH:+:$PYTHONPATH}"
            label="base $base_sha"
        else
            path="${PYTHONPATH:-}"
            label="this $head_sha"
        fi
        echo "=== round $round, $label"
        PYTHONPATH="$path" ctr-models bench --suite "$SUITE" "$@" \
            | sed -e "s/^/[$label] /"
    done
done
