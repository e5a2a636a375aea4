#!/usr/bin/env bash
# A device's throughput report in one command: writes benches/results/gpu-<device>.md with its
# provenance (commit, date, device and driver, CPU, every command run) and
#   1. the bulk rows and the memory-bandwidth (copy) probe: `asg bench --quick --bulk-only`;
#   2. the main job's shading per pixel for every shading method: `asg render` at the report's
#      size, one method at a time (the GPU rows' device time / pixels);
#   3. the engine example's frame (`examples/engine.rs`) at the same size, with each method where
#      the example takes `--method`, and its shading pass alone (the library's G-buffer pass).
#
# Sizes: 1920x1080 on a real GPU (a few minutes); on lavapipe / llvmpipe (Mesa's CPU Vulkan,
# detected from the device name) or with --small, 160x90 and one timed run of the bulk rows
# (under two minutes on 2 cores).
#
#   scripts/gpu-report.sh [--small] [--no-build] [--out FILE]
#
# --no-build: use the binaries already in target/release (the engine part is left out, with a
# note, where its example is not built).
#
# METHODS (environment): the shading methods to render, space-separated; default: the values
# `asg render --help` lists for --method.
set -euo pipefail
cd "$(dirname "$0")/.."

command_line="scripts/gpu-report.sh${*:+ $*}"
small=0
build=1
out=""
while [ $# -gt 0 ]; do
    case "$1" in
        --small) small=1 ;;
        --no-build) build=0 ;;
        --out) out="$2"; shift ;;
        -h | --help) sed -n '2,18p' "$0"; exit 0 ;;
        *) echo "gpu-report: unknown argument $1 (known: --small, --no-build, --out FILE)" >&2; exit 2 ;;
    esac
    shift
done

asg=target/release/asg
engine=target/release/examples/engine
if [ "$build" = 1 ]; then
    echo "gpu-report: building asg and the engine example (release)"
    cargo build --release --quiet --bin asg --example engine
fi
[ -x "$asg" ] || { echo "gpu-report: no $asg (run without --no-build)" >&2; exit 1; }

# The device and driver, from vulkaninfo where it is installed, else from asg bench's own line.
device="" driver=""
if command -v vulkaninfo >/dev/null 2>&1; then
    summary=$(vulkaninfo --summary 2>/dev/null || true)
    device=$(awk -F' = ' '/deviceName/ {print $2; exit}' <<<"$summary")
    driver=$(awk -F' = ' '/driverName/ {n=$2} /driverInfo/ {i=$2} END {print n " (" i ")"}' <<<"$summary")
fi
if [ -z "$device" ]; then
    device=$("$asg" bench --bulk-only --quick --runs 1 --out "$(mktemp -d)" 2>/dev/null \
        | sed -n 's/^device: //p' | head -1)
    driver="(vulkaninfo not installed)"
fi
[ -n "$device" ] || { echo "gpu-report: no Vulkan device found" >&2; exit 1; }
case "$device" in
    *llvmpipe* | *lavapipe*) small=1 ;;
esac
if [ "$small" = 1 ]; then
    width=160 height=90 runs=1
else
    width=1920 height=1080 runs=3
fi
slug=$(tr 'A-Z' 'a-z' <<<"$device" | sed 's/([^)]*)//g; s/[^a-z0-9]\+/-/g; s/^-//; s/-$//')
out=${out:-benches/results/gpu-$slug.md}

methods=${METHODS:-$("$asg" render --help | tr '\n' ' ' \
    | sed -n 's/.*--method <METHOD>[^[]*\[possible values: \([^]]*\)\].*/\1/p' | tr -d ',')}
[ -n "$methods" ] || { echo "gpu-report: no shading methods (set METHODS)" >&2; exit 1; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
started=$(date +%s)
commit=$(git rev-parse HEAD 2>/dev/null || echo unknown)
git diff --quiet HEAD -- 2>/dev/null || commit="$commit (with uncommitted changes)"
cpu=$(awk -F': ' '/model name/ {print $2; exit}' /proc/cpuinfo 2>/dev/null || echo unknown)

# Runs "$@", logging the command into the report's list; output to $work/log.
commands=()
run() {
    echo "gpu-report: + $*"
    commands+=("$*")
    "$@" >"$work/log" 2>&1 || { cat "$work/log" >&2; echo "gpu-report: failed: $*" >&2; exit 1; }
}

{
    echo "# GPU report: $device"
    echo
    echo "- device: \`$device\`"
    echo "- driver: \`$driver\`"
    echo "- CPU: \`$cpu, $(nproc) threads\`"
    echo "- commit: \`$commit\`"
    echo "- date: \`$(date -u '+%Y-%m-%d %H:%M:%S UTC')\`"
    echo "- command: \`$command_line\`"
    echo "- size: ${width}x${height}$([ "$small" = 1 ] && echo ' (small: lavapipe or --small)')"
    echo "- shading methods: $methods"
} >"$work/head.md"

# 1. Bulk rows and the copy probe.
run "$asg" bench --quick --bulk-only --runs "$runs" --out "$work/bench"
{
    echo
    echo "## Bulk rows and the copy probe (\`asg bench --quick --bulk-only\`)"
    echo
    # The bench's own sections, without its title and provenance (above).
    sed -n '/^## Peers/,/^## GPU over CPU/p' "$work/bench/bench.md" | sed '$d' | sed 's/^## /### /'
    grep '^- bulk isa:' "$work/bench/bench.md" || true
} >"$work/bench.md"

# 2. The main job's shading per pixel: asg render, one method at a time (the GPU rows).
px=$((width * height))
{
    echo
    echo "## The main job's shading at ${width}x${height} (\`asg render\`)"
    echo
    echo "Device time of each GPU variant (one warm run after one warm-up; the render's own table"
    echo "has the CPU rows and errors) and per pixel ($px pixels)."
    echo
    echo "| method | variant | device ms | ns / pixel | host ms (end to end) |"
    echo "|---|---|---|---|---|"
} >"$work/render.md"
for m in $methods; do
    run "$asg" render --width "$width" --height "$height" --method "$m" --reference-panels 1 \
        --out "$work/render-$m"
    # Rows: | variant | errors… | time (host) | time (device) |
    grep '^| .*GPU' "$work/log" | awk -F' *\\| *' -v m="$m" -v px="$px" '{
        n = NF - 1; dev = $n; host = $(n - 1); sub(/ ms/, "", dev); sub(/ ms/, "", host);
        ns = (dev ~ /^[0-9.]+$/) ? sprintf("%.2f", dev * 1e6 / px) : "—";
        printf "| %s | %s | %s | %s | %s |\n", m, $2, dev, ns, host
    }' >>"$work/render.md"
done

# 3. The engine example: its frame, with each method where it takes --method.
{
    echo
    echo "## The engine example at ${width}x${height} (\`examples/engine.rs\`)"
    echo
    echo "Device time per frame (G-buffer raster, the library's shading pass, tonemap, forward"
    echo "path, copies) and of the shading pass alone (\`GbufferPass::record\`: the G-buffer pass),"
    echo "by its timestamps, the median over 5 frames (a frame after a new pipeline can carry the"
    echo "driver's deferred shader compilation); host wall time the mean, readback included."
    echo
    echo "| method | frame ms | G-buffer (shading) pass ms | shading pixels/s | host wall ms / frame |"
    echo "|---|---|---|---|---|"
} >"$work/engine.md"
engine_help=$([ -x "$engine" ] && "$engine" --help 2>&1 || true)
if [ ! -x "$engine" ]; then
    engine_methods=""
    echo >>"$work/engine.md"
    echo "(Not measured: $engine is not built; run without --no-build.)" >>"$work/engine.md"
elif grep -q -- '--method' <<<"$engine_help"; then
    engine_methods=$methods
else
    engine_methods="default"
fi
for m in $engine_methods; do
    flags=(--size "${width}x${height}" --frames 5 --out "$work/engine-$m")
    [ "$m" = default ] || flags+=(--method "$m")
    run "$engine" "${flags[@]}"
    sed -n 's/^device time (median over the frames): frame \([0-9.]*\) ms, shading pass \([0-9.]*\) ms (\([0-9.e+]*\) pixels\/s); host wall time per frame \([0-9.]*\) ms.*/\1 \2 \3 \4/p' \
        "$work/log" | while read -r f s r w; do
        echo "| $m | $f | $s | $r | $w |" >>"$work/engine.md"
    done
done
if [ "$engine_methods" = default ] && [ -x "$engine" ]; then
    echo >>"$work/engine.md"
    echo "(The engine example takes no --method: one row, its default shading method.)" >>"$work/engine.md"
fi

{
    echo
    echo "## Commands"
    echo
    for c in "${commands[@]}"; do echo "- \`$c\`"; done
    echo
    echo "Report written in $(($(date +%s) - started)) s."
} >"$work/tail.md"

mkdir -p "$(dirname "$out")"
cat "$work/head.md" "$work/bench.md" "$work/render.md" "$work/engine.md" "$work/tail.md" >"$out"
echo "gpu-report: wrote $out"
