#!/usr/bin/env bash
# The process stack's speed, in release: lockstep speed of config/single.toml
# (simulated seconds per wall second), and realtime runs at 200 Hz and 1 kHz (release
# lateness p50/p99/max and missed deadlines). Prints what `winch up` reports.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --bins
bin="${CARGO_TARGET_DIR:-target}/release"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "== lockstep, config/single.toml, 60 s simulated"
"$bin"/winch up config/single.toml --lockstep --duration 60 --record "$out/lockstep.wlog"
for hz in 200 1000; do
  daq=$([ "$hz" = 1000 ] && echo 2000.0 || echo 1200.0)
  sed -e "s/^rate_hz = .*/rate_hz = $hz.0/" -e "s/^f_c = 8.0/f_c = 8.0\ndaq_rate_hz = $daq/" \
    config/single.toml > "$out/rt$hz.toml"
  echo "== realtime, $hz Hz, 30 s"
  "$bin"/winch up "$out/rt$hz.toml" --realtime --duration 30 --record "$out/rt$hz.wlog"
done
