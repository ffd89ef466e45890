#!/usr/bin/env bash
# The main job: bootstrap (idempotent), then bring up the simulated stack with ctr-bringup.
#   tools/run_stack.sh           run until Ctrl-C
#   tools/run_stack.sh --smoke   start the nodes, check topics and services, stop (exit 0 = passed)
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$ROOT/tools/bootstrap.sh"
# shellcheck disable=SC1091
. "$ROOT/env.sh"
exec ctr-bringup "$@"
