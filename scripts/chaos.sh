#!/usr/bin/env bash
# A seeded chaos run of the lab: every kind of process SIGKILLed at random moments
# during a realtime run (SEED, DURATION to change); prints each kill's restart time
# and recovery, the tension range, the largest θ_c step, the log's completeness.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --bins
bin="${CARGO_TARGET_DIR:-target}/release"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$bin"/winch chaos config/lab.toml --seed "${SEED:-1}" --duration "${DURATION:-60}" \
  --out "$out/chaos" --json "$out/chaos.json"
