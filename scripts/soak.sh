#!/usr/bin/env bash
# The long "over time" runs (docs/performance.md, "Over time"), on lavapipe unless ASG_DEVICE
# says otherwise, without the validation layer (its own bookkeeping grows with every object):
# the element-wise ops (2,000 rounds), 1,000 renders of small scenes, and the engine example
# for 2,000 frames at 32x24 with its lights and materials changing every 5 frames.
#
# `scripts/soak.sh eval [LINES] [BACKEND]` instead: the peak resident memory and wall time of
# `asg eval --backend BACKEND` (release build; default 10^7 lines, cpu) over generated eval and
# integral requests (alternating, 145 bytes a line on average), piped through, never stored
# (docs/performance.md, "Memory of asg eval").
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = eval ]; then
    lines=${2:-10000000}
    backend=${3:-cpu}
    cargo build --release --bin asg
    python3 -c '
import math, sys
n = int(sys.argv[1])
buf = []
for i in range(n):
    t = (i % 1000) * 0.001
    s, c = math.sin(t), math.cos(t)
    lam, mu = 1.5 + (i % 97) * 0.25, 0.5 + (i % 13) * 0.125
    asg = "{\"x\":[%.8f,%.8f,0],\"y\":[%.8f,%.8f,0],\"z\":[0,0,1],\"lambda\":%g,\"mu\":%g,\"c\":1}" % (
        c, s, -s, c, lam, mu)
    if i % 2 == 0:
        buf.append("{\"id\":%d,\"op\":\"eval\",\"asg\":%s,\"v\":[0.6,0,0.8]}\n" % (i, asg))
    else:
        buf.append("{\"id\":%d,\"op\":\"integral\",\"asg\":%s}\n" % (i, asg))
    if len(buf) >= 10000:
        sys.stdout.write("".join(buf))
        buf = []
sys.stdout.write("".join(buf))
' "$lines" |
        /usr/bin/time -v target/release/asg eval --backend "$backend" 2>&1 >/dev/null |
        grep -E 'Maximum resident|Elapsed|Exit status'
    exit 0
fi
export ASG_REQUIRE_GPU=1 ASG_VALIDATION=0
ASG_SOAK_ROUNDS=2000 cargo test --test gpu_soak -- --nocapture
ASG_SOAK_RENDERS=1000 cargo test --test render_soak -- --nocapture
ASG_ENGINE_SOAK_FRAMES=2000 cargo test --test engine many_frames -- --nocapture
