#!/usr/bin/env bash
# Set up (Debian packages) and build photoinj in build/<preset> (default: release).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
preset="${1:-release}"
bash "$here/tools/setup.sh"
cd "$here"
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset"
