#!/usr/bin/env bash
# The main job: system setup (lavapipe, Vulkan loader, shaderc's static libraries), then the
# built-in default scene rendered on the Vulkan device and the CPU against ground truth,
# images into out/ and the table of error and time on stdout. Extra arguments go to `asg`
# (e.g. `scripts/run.sh render --scene my.json`, `scripts/run.sh eval < requests.jsonl`).
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh
echo "run: + cargo run --release -- $*"
cargo run --release -- "$@"
