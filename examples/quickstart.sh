#!/usr/bin/env bash
# The README's main job on the embedded default: set up .venv (if needed), then run the scripted
# policy reset-free in the simulator and write a video of it to outputs/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/setup.sh
.venv/bin/ariel-demo --trials 8 --output outputs/demo/scripted_reset_free.gif "$@"
