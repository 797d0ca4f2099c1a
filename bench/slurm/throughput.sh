#!/usr/bin/env bash
# Throughput of a Slurm sweep on the one-node cluster of bench/slurm/cluster.sh
# against the tasks of the array and --threads (CPUs per task), next to a
# one-machine `armctl sweep`: RUNS draws (default 2000) of
# scenarios/sweeps/friction-mc.toml. Each Slurm row is timed from
# `armctl sweep --slurm N --submit` to the end of the array and of the merge
# job (polling squeue every 0.2 s), next to the tasks' own times from their
# logs (the difference is Slurm's scheduling), and its runs.csv is compared
# with the one-machine one. Every row is measured REPEAT times (default 3), the rows
# interleaved, and the best is kept: other work on the machine only slows a
# measurement down. Prints a Markdown table.
# Usage (as root): bash bench/slurm/throughput.sh [RUNS] [REPEAT]
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
CLUSTER_NAME=bench/slurm/throughput.sh
. bench/slurm/cluster.sh
runs=${1:-1000}
repeat=${2:-3}

cluster_install
cargo build --release -p armctl-cli --quiet
ARMCTL=$ROOT/target/release/armctl
trap cluster_stop EXIT
cluster_start
W=$CLUSTER_DIR/work
mkdir -p "$W"
sed -e "s#^base = \"../repaired/#base = \"$ROOT/scenarios/repaired/#" \
  -e "s/^samples = .*/samples = $runs/" scenarios/sweeps/friction-mc.toml > "$W/sweep.toml"

now() { date +%s.%N; }
gone() { [ -z "$(squeue -h -r -j "$1" -o %i 2> /dev/null)" ]; }
declare -A best_array best_merged all same best_task task_rate
keep() { # keep KEY ARRAY_S MERGED_S
  all[$1]="${all[$1]:-}${all[$1]:+, }$3"
  if [ -z "${best_merged[$1]:-}" ] || awk -v a="$3" -v b="${best_merged[$1]}" 'BEGIN { exit !(a < b) }'; then
    best_merged[$1]=$3
    best_array[$1]=$2
  fi
}
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }

configs=("1 1" "1 2" "2 1" "2 2" "4 1" "4 2" "8 1")
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
for ((r = 1; r <= repeat; r++)); do
  for t in 1 2; do
    a=$(now)
    "$ARMCTL" sweep "$W/sweep.toml" --out "$W/one-$t" --threads "$t" > /dev/null
    b=$(now)
    keep "one $t" - "$(secs "$a" "$b")"
  done
  for cfg in "${configs[@]}"; do
    read -r n t <<< "$cfg"
    d=$W/slurm-$n-$t-$r
    a=$(now)
    "$ARMCTL" sweep "$W/sweep.toml" --slurm "$n" --threads "$t" --out "$d" --submit > /dev/null
    array=$(awk '$1 == "array" { print $2 }' "$d/slurm/submitted")
    merge=$(awk '$1 == "merge" { print $2 }' "$d/slurm/submitted")
    until gone "$array"; do sleep 0.2; done
    b=$(now)
    until gone "$merge"; do sleep 0.2; done
    c=$(now)
    keep "slurm $n $t" "$(secs "$a" "$b")" "$(secs "$a" "$c")"
    # The tasks' own times, from their logs ("R runs in S s -> ...").
    task=$(cat "$d"/slurm/logs/*-"${array}"_*.out | awk '/ runs in / {
        r += $1; s += $4; if ($4 > m) m = $4 } END { printf "%.1f %.0f", m, r / s }')
    read -r longest per <<< "$task"
    if [ -z "${best_task[$n $t]:-}" ] || awk -v a="$longest" -v b="${best_task[$n $t]}" 'BEGIN { exit !(a < b) }'; then
      best_task[$n $t]=$longest
      task_rate[$n $t]=$per
    fi
    cmp -s "$W/one-2/runs.csv" "$d/runs.csv" || same[$n $t]=no
    rm -rf "$d"
  done
done

echo
echo "$runs runs of friction-mc.toml (20 s each at 1 ms, repaired design), best of $repeat;" \
  "$(nproc) CPUs; $(date -u '+%Y-%m-%d %H:%M UTC'); load average before: $load_before," \
  "after: $(cut -d' ' -f1-3 /proc/loadavg)"
echo
echo "| how | tasks | --threads | longest task (s) | runs/s of one task | array done (s) | merged (s) | runs/s to merged | all merged (s) | runs.csv identical |"
echo "|---|---|---|---|---|---|---|---|---|---|"
rate() { awk -v s="$1" -v n="$runs" 'BEGIN { printf "%.0f", n / s }'; }
for t in 1 2; do
  k="one $t"
  echo "| one machine | - | $t | - | - | - | ${best_merged[$k]} | $(rate "${best_merged[$k]}") | ${all[$k]} | - |"
done
for cfg in "${configs[@]}"; do
  read -r n t <<< "$cfg"
  k="slurm $n $t"
  echo "| Slurm | $n | $t | ${best_task[$n $t]} | ${task_rate[$n $t]} | ${best_array[$k]} | ${best_merged[$k]} | $(rate "${best_merged[$k]}") | ${all[$k]} | ${same[$n $t]:-yes} |"
done
