#!/usr/bin/env bash
# Every feature set an embedder takes builds clean, warnings denied: `cargo fmt --check`, clippy on
# every target with the default features, then clippy and the library's unit tests for each other
# feature set (what an engine takes: `gpu`, `gpu,loader`; the shading application `render`; the
# `asg eval` stream `eval`; the math alone with no feature).
set -euo pipefail
cd "$(dirname "$0")/.."

echo "features: + cargo fmt --check"
cargo fmt --check

echo "features: + cargo clippy --all-targets -- -D warnings"
cargo clippy --all-targets -- -D warnings

for set in "" gpu gpu,loader render eval; do
    args=(--no-default-features)
    [ -z "$set" ] || args+=(--features "$set")
    echo "features: + cargo clippy --lib ${args[*]} -- -D warnings"
    cargo clippy --lib "${args[@]}" -- -D warnings
    echo "features: + cargo test --lib ${args[*]}"
    cargo test --lib "${args[@]}"
done
