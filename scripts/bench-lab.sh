#!/usr/bin/env bash
# The lab at full size: 8 winches at 1 kHz in realtime for 10 minutes (DURATION=s to
# change) on this machine: missed deadlines and release lateness p50/p99/max (what
# `winch up` reports), and each process's CPU time and its own cycle lateness p99/max
# (the supervisor's last status).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --bins
bin="${CARGO_TARGET_DIR:-target}/release"
duration=${DURATION:-600}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
mkdir -p "$out/run"
sed -e 's/^winches = 4 .*/winches = 8/' -e 's/^rate_hz = 200.0/rate_hz = 1000.0/' \
  -e 's/^daq_rate_hz = 1200.0/daq_rate_hz = 2000.0/' config/lab.toml > "$out/lab8.toml"
grep -q '^winches = 8' "$out/lab8.toml" && grep -q '^rate_hz = 1000.0' "$out/lab8.toml"
echo "== 8 winches, 1 kHz, realtime, $duration s"
WINCH_RUN_DIR="$out/run" "$bin"/winch up "$out/lab8.toml" --realtime \
  --duration "$duration" --record "$out/lab8.wlog"
echo "== per process (the supervisor's last status; cpu time over the run)"
"$bin"/winch status --run "$out/run"
