#!/usr/bin/env bash
# IPC benchmark (issue 3, "Speed", first bullet): end-to-end latency of the 4-process
# pipeline sensor-acq -> estimator -> controller -> servo-driver, over iceoryx2 +
# WaitSet and over Unix domain sockets in the same run, ping-pong and paced at 1 kHz.
# Prints p50, p99 and max and the ratios. Extra arguments go to pipeline-bench
# (e.g. --cycles 20000, --paced-cycles 10000).
#
# CARGO_TARGET_DIR defaults to target/; on the shared build machines use e.g.
#   CARGO_TARGET_DIR=/work/target-bench scripts/bench-ipc.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p pipeline-bench
target="${CARGO_TARGET_DIR:-target}"
exec "$target/release/pipeline-bench" --cycles 100000 --paced-hz 1000 "$@"
