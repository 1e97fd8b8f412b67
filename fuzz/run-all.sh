#!/usr/bin/env bash
# Runs every fuzz target for $SECS seconds (default 600), two at a time, at the lowest priority,
# from the seed corpus in corpus/<target>/ (grown in place); crashes land in artifacts/<target>/.
# Needs cargo-fuzz (`cargo install cargo-fuzz`); stable Rust with RUSTC_BOOTSTRAP=1.
set -uo pipefail
cd "$(dirname "$0")"
secs="${SECS:-600}"
export RUSTC_BOOTSTRAP=1
cargo fuzz build -s none -O
run() {
  mkdir -p "artifacts/$1" "logs"
  nice -n 19 cargo fuzz run -s none -O "$1" "corpus/$1" -- -max_total_time="$secs" -rss_limit_mb=2048 \
    -artifact_prefix="artifacts/$1/" > "logs/$1.log" 2>&1
  echo "$1: exit $? $(grep -E '^Done|^#[0-9]+.*DONE' "logs/$1.log" | tail -1)"
}
targets=(config checkpoint bridge_reply scenario_json action_csv paper_csv)
for ((i = 0; i < ${#targets[@]}; i += 2)); do
  run "${targets[i]}" &
  [[ -n "${targets[i+1]:-}" ]] && run "${targets[i+1]}" &
  wait
done
