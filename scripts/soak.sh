#!/usr/bin/env bash
# The long "over time" runs (docs/performance.md, "Over time"), on lavapipe unless ASG_DEVICE
# says otherwise, without the validation layer (its own bookkeeping grows with every object):
# the element-wise ops (2,000 rounds), 1,000 renders of small scenes, and the engine example
# for 2,000 frames at 32x24 with its lights and materials changing every 5 frames.
set -euo pipefail
cd "$(dirname "$0")/.."
export ASG_REQUIRE_GPU=1 ASG_VALIDATION=0
ASG_SOAK_ROUNDS=2000 cargo test --test gpu_soak -- --nocapture
ASG_SOAK_RENDERS=1000 cargo test --test render_soak -- --nocapture
ASG_ENGINE_SOAK_FRAMES=2000 cargo test --test engine many_frames -- --nocapture
