#!/usr/bin/env bash
# Runs every fuzz target for SECS seconds (default 60) with the limits of docs/ROBUSTNESS.md
# and prints the last libFuzzer status line of each. Seed first with fuzz/seed.sh.
set -uo pipefail
secs=${1:-60}
cd "$(dirname "$0")"
for t in gltf bvh aseprite mdd pc2 mcc timeline graph; do
  mkdir -p corpus/$t artifacts/$t
  cargo +nightly fuzz run -O $t corpus/$t -- -rss_limit_mb=1024 -timeout=10 \
    -max_total_time=$secs -artifact_prefix=artifacts/$t/ -print_final_stats=1 \
    > /tmp/fuzz-$t.log 2>&1
  echo "$t: exit $? $(grep -E '^#[0-9]+' /tmp/fuzz-$t.log | tail -1)"
  grep -E "stat::number_of_executed_units|SUMMARY|panicked|ERROR" /tmp/fuzz-$t.log | head -3
done
