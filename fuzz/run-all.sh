#!/bin/sh
# Runs every fuzz target in turn (one at a time: libFuzzer uses one core), then minimises its
# corpus in place. Usage: fuzz/run-all.sh [SECONDS_PER_TARGET] [MAX_RUNS]  (from the repo root)
set -e
secs=${1:-1800}
runs=${2:-1000000}
cd "$(dirname "$0")"
for t in eval_stream scene envmap math; do
    dict=""
    [ "$t" = eval_stream ] && dict="-dict=eval.dict"
    cargo +nightly fuzz run "$t" -- -max_total_time="$secs" -runs="$runs" -timeout=10 $dict \
        2>&1 | tee "artifacts/$t.log" | grep -E "^#[0-9]+ +(DONE|INITED)|Done|crash|ERROR" || true
    cargo +nightly fuzz cmin "$t" >/dev/null 2>&1
    echo "$t: corpus $(ls "corpus/$t" | wc -l) files, $(du -sh "corpus/$t" | cut -f1)"
done
