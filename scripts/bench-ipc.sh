#!/usr/bin/env bash
# IPC benchmark (issue 3, "Speed", first bullet): end-to-end latency over iceoryx2 and
# over Unix domain sockets, in the same run, each role a separate process, ping-pong
# (the next sample goes out only when every receiver has acked the last one):
#   pipeline  sensor-acq -> estimator -> controller -> servo-driver (real control math)
#   paced     the same at 1 kHz
#   fanout    1 publisher -> 3 subscribers (logger, estimator, controller), 72 B sample
#   large     1 publisher -> 1 subscriber, 176 B (msgs::EstimateMsg), 4 KiB, 64 KiB
# each over five variants (pipeline-bench's default --variants), the data always by
# iceoryx2 publish-subscribe but for uds, the wake-ups differing:
#   stack         the stack's own ports (runtime::Pub::send rings the topic's futex
#                 bell, runtime::Inputs::arm + Armed::wait sleeps in futex_waitv):
#                 what the stack costs, the first row of every table
#   iox-waitset   an iceoryx2 event service beside the topic, waited on with a
#                 WaitSet (the stack's way before its bells)
#   iox-listener  the same event, the listener's blocking wait (Listener::timed_wait)
#   iox-poll      the same event, poll(2) on the listener and its non-blocking drain
#   uds           Unix domain stream sockets, blocking reads
#
# Prints one table per case: p50, p99 and max [µs] of each variant (medians of 3
# rounds, the variants' order rotated each round, each round listed), the ratio
# uds / stack for p50 and p99, the lost wake-ups (a wait that timed out and then found
# its input) and samples iceoryx2 lost (published again); then the same without the
# paced case under SCHED_FIFO 50 (as root; else it is left out). Also writes the
# numbers to out/bench-ipc.json and out/bench-ipc-fifo.json. About 5 minutes on 2
# cores. Every iceoryx2 run has its own namespace and leaves nothing in /dev/shm (nor
# its bell table), also when interrupted. Extra arguments go to both runs of
# pipeline-bench (e.g. --cycles 50000, --cpus 0, --variants stack,uds).
#
# CARGO_TARGET_DIR defaults to target/; on the shared build machines use e.g.
#   CARGO_TARGET_DIR=/work/target-bench scripts/bench-ipc.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p pipeline-bench
target="${CARGO_TARGET_DIR:-target}"
mkdir -p out
"$target/release/pipeline-bench" --cycles 20000 --warmup 1000 --paced-hz 1000 \
    --paced-cycles 3000 --repeat 3 --json out/bench-ipc.json "$@"
echo
if [ "$(id -u)" != 0 ]; then
    echo "== not root: the SCHED_FIFO run is left out"
    exit 0
fi
echo "== the same under SCHED_FIFO 50 (every role process; the parent stays SCHED_OTHER)"
"$target/release/pipeline-bench" --cycles 20000 --warmup 1000 --cases pipeline,fanout,large \
    --repeat 3 --fifo 50 --json out/bench-ipc-fifo.json "$@"
