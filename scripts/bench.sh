#!/usr/bin/env bash
# Benchmarks a person runs: one control cycle (criterion) and the full paper
# reproduction in release. Prints medians and wall times.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo bench -p control --bench cycle -- --noplot
cargo build --release -p winch
bin="${CARGO_TARGET_DIR:-target}/release"
for i in 1 2 3; do
  /usr/bin/time -f "winch paper: %e s wall, %M kB max RSS" "$bin"/winch paper --out target/bench-paper >/dev/null
done
