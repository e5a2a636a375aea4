#!/usr/bin/env bash
# The test command: system setup, the device in the log, fmt and clippy on every feature set
# (scripts/features.sh), then every target's tests and the doc tests on the Vulkan device (lavapipe where there is no GPU) with validation on. A missing device fails
# (ASG_REQUIRE_GPU=1) instead of skipping.
#
# Not --release: the test profile is opt-level 2 (dependencies too, Cargo.toml), so one
# build serves `cargo build` and the tests; --release would compile everything a second time.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh

export ASG_REQUIRE_GPU=1
export ASG_VALIDATION=1

if command -v vulkaninfo >/dev/null 2>&1; then
    echo "test: vulkaninfo --summary"
    # vulkaninfo warns about a missing display / XDG_RUNTIME_DIR on headless hosts; harmless.
    vulkaninfo --summary 2>/dev/null || echo "test: vulkaninfo failed (no device?)"
fi

# Formatting, clippy with warnings denied, and every feature set an embedder takes.
scripts/features.sh

echo "test: + cargo test --all-targets $*"
log=$(mktemp)
trap 'rm -f "$log"' EXIT
set +e
cargo test --all-targets --no-fail-fast "$@" 2>&1 | tee "$log"
status=${PIPESTATUS[0]}
# --all-targets leaves out the doc tests (the examples in the API docs): run them too.
echo "test: + cargo test --doc $*"
cargo test --doc --no-fail-fast "$@" 2>&1 | tee -a "$log"
doc_status=${PIPESTATUS[0]}
[ "$status" -ne 0 ] || status=$doc_status
set -e
# One closing line for the whole suite (cargo prints one "test result" per test binary, and the
# last binary, an example's unit tests, has none): the sums over every binary.
awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
     END { printf "tests: %d passed, %d failed\n", p, f }' "$log"
exit "$status"
