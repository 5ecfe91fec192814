#!/usr/bin/env bash
# Set up, build and run the whole test suite (README's second command; .ci/run calls this).
#   tools/test.sh [preset]   preset: release (default), debug or asan
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
preset="${1:-release}"
bash "$here/tools/build.sh" "$preset"
cd "$here"
ctest --preset "$preset"
