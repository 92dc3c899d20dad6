#!/usr/bin/env bash
# The project's commands. Each one first runs scripts/setup.sh (idempotent: a few seconds when
# nothing changed), then runs in the environment of env.sh.
#
#   bash run.sh demo    the main job: the whole graph on the embedded default (the simulators)
#   bash run.sh test    the linter, the purity check and the test suite (what CI runs)
#   bash run.sh setup   only the set-up
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$ROOT"

usage() { sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; }

command="${1:-}"
[ $# -gt 0 ] && shift
case "$command" in
    demo|test|setup) ;;
    -h|--help|help) usage; exit 0 ;;
    *) usage >&2; exit 2 ;;
esac

bash "$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/env.sh"

case "$command" in
    setup)
        legged-terrain info
        ;;
    demo)
        legged-terrain demo "$@"
        ;;
    test)
        echo '[test] ruff (ruff.toml: 99 columns, single quotes)'
        ruff check .
        echo '[test] purity: no ROS in the pure cores'
        python scripts/check_purity.py
        # Two workers (pytest-xdist), each with a ROS domain of its own (test/conftest.py): most
        # tests wait on DDS and on processes they start. Tests of one module share a worker, so
        # a module's fixtures are built once. `bash run.sh test -n 0` runs them in one process.
        echo '[test] pytest (2 workers)'
        python -m pytest -n 2 --dist loadscope "$@"
        ;;
esac
