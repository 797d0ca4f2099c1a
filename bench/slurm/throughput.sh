#!/usr/bin/env bash
# Throughput of a Slurm sweep on the one-node cluster of bench/slurm/cluster.sh
# against the tasks of the array and --threads (CPUs per task), next to a
# one-machine `armctl sweep`: RUNS draws (default 2000) of
# scenarios/sweeps/friction-mc.toml. Each Slurm row is timed from
# `armctl sweep --slurm N --submit` to the end of the array and of the merge
# job (polling squeue every 0.2 s), and its runs.csv is compared with the
# one-machine one. Prints a Markdown table.
# Usage (as root): bash bench/slurm/throughput.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
CLUSTER_NAME=bench/slurm/throughput.sh
. bench/slurm/cluster.sh
runs=${1:-2000}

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
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }
rate() { awk -v a="$1" -v b="$2" -v n="$runs" 'BEGIN { printf "%.0f", n / (b - a) }'; }
gone() { [ -z "$(squeue -h -r -j "$1" -o %i 2> /dev/null)" ]; }

echo
echo "$runs runs of friction-mc.toml (20 s each at 1 ms, repaired design); $(nproc) CPUs; $(date -u '+%Y-%m-%d %H:%M UTC'); load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
echo
echo "| how | tasks | --threads | array done (s) | merged (s) | runs/s to merged | runs.csv identical |"
echo "|---|---|---|---|---|---|---|"
for t in 1 2; do
  a=$(now)
  "$ARMCTL" sweep "$W/sweep.toml" --out "$W/one-$t" --threads "$t" > /dev/null
  b=$(now)
  echo "| one machine | - | $t | - | $(secs "$a" "$b") | $(rate "$a" "$b") | - |"
done
for cfg in "1 1" "1 2" "2 1" "2 2" "4 1" "4 2" "8 1" "16 1"; do
  read -r n t <<< "$cfg"
  d=$W/slurm-$n-$t
  a=$(now)
  "$ARMCTL" sweep "$W/sweep.toml" --slurm "$n" --threads "$t" --out "$d" --submit > /dev/null
  array=$(awk '$1 == "array" { print $2 }' "$d/slurm/submitted")
  merge=$(awk '$1 == "merge" { print $2 }' "$d/slurm/submitted")
  until gone "$array"; do sleep 0.2; done
  b=$(now)
  until gone "$merge"; do sleep 0.2; done
  c=$(now)
  same=no
  cmp -s "$W/one-2/runs.csv" "$d/runs.csv" && same=yes
  echo "| Slurm | $n | $t | $(secs "$a" "$b") | $(secs "$a" "$c") | $(rate "$a" "$c") | $same |"
done
echo
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
