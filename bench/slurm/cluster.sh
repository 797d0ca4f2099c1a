# shellcheck shell=bash
# A one-node Slurm cluster on this machine, private to one run: its own
# munge key and socket, ports, state, spool and logs in a temporary
# directory. Sourced by bench/slurm/test.sh and bench/slurm/throughput.sh.
#
#   cluster_install   installs slurm-wlm and munge with apt-get if missing
#                     (or skips: exit 77 with the reason)
#   cluster_start     starts munged (as the munge user), slurmctld and slurmd,
#                     exports SLURM_CONF for sbatch, squeue, ..., and waits
#                     for the node to be idle (or skips: exit 77)
#   cluster_stop      cancels the cluster's jobs and stops every daemon it
#                     started, by process id (set as the EXIT trap), then
#                     removes the temporary directory unless CLUSTER_KEEP=1
#
# The caller sets CLUSTER_NAME (for messages). The daemons run in the
# foreground (-D, --foreground) in the background of this shell, so $! is
# each daemon's own process id.

CLUSTER_SKIP=77
CLUSTER_PIDS=()
CLUSTER_DIR=

cluster_skip() {
  echo "${CLUSTER_NAME:-slurm}: SKIPPED: $*"
  exit "$CLUSTER_SKIP"
}

cluster_install() {
  [ "$(id -u)" = 0 ] ||
    cluster_skip "not root: installing Slurm and starting munged, slurmctld and slurmd need root"
  local c missing=()
  for c in munged slurmctld slurmd sbatch squeue scancel scontrol sinfo setpriv; do
    command -v "$c" > /dev/null || missing+=("$c")
  done
  [ "${#missing[@]}" = 0 ] && return 0
  command -v apt-get > /dev/null ||
    cluster_skip "${missing[*]} not installed and no apt-get to install slurm-wlm and munge"
  echo "installing slurm-wlm and munge with apt-get (missing: ${missing[*]})"
  local log t0=$SECONDS
  log=$(mktemp)
  if ! { timeout 300 apt-get update -q &&
    DEBIAN_FRONTEND=noninteractive timeout 600 apt-get install -y -q \
      --no-install-recommends slurm-wlm munge; } > "$log" 2>&1; then
    tail -n 5 "$log"
    rm -f "$log"
    cluster_skip "apt-get could not install slurm-wlm and munge (package source unreachable?)"
  fi
  rm -f "$log"
  echo "installed in $((SECONDS - t0)) s: slurm-wlm $(dpkg-query -W -f='${Version}' slurm-wlm 2> /dev/null)"
}

# A TCP port nothing listens on (from /proc/net/tcp and tcp6).
cluster_free_port() {
  local p hex
  while :; do
    p=$((20000 + RANDOM % 40000))
    hex=$(printf ':%04X' "$p")
    if ! awk -v p="$hex" 'FNR > 1 && $4 == "0A" && substr($2, length($2) - 4) == p { f = 1 }
        END { exit !f }' /proc/net/tcp /proc/net/tcp6 2> /dev/null; then
      echo "$p"
      return
    fi
  done
}

cluster_logs() {
  local f
  for f in "$CLUSTER_DIR"/log/*; do
    [ -s "$f" ] || continue
    echo "--- $f (last lines)"
    tail -n 15 "$f"
  done
}

cluster_start() {
  id munge > /dev/null 2>&1 || cluster_skip "no munge user (is the munge package installed?)"
  CLUSTER_DIR=$(mktemp -d /tmp/armctl-slurm.XXXXXX)
  chmod 755 "$CLUSTER_DIR"
  local d=$CLUSTER_DIR
  mkdir -p "$d/log" "$d/state" "$d/spool" "$d/munge" "$d/munge-key"
  # munged refuses a key others can read and a socket directory others
  # cannot enter.
  chown munge:munge "$d/munge" "$d/munge-key"
  chmod 755 "$d/munge"
  chmod 700 "$d/munge-key"
  dd if=/dev/urandom of="$d/munge-key/munge.key" bs=1024 count=1 status=none
  chown munge:munge "$d/munge-key/munge.key"
  chmod 400 "$d/munge-key/munge.key"
  touch "$d/log/munged.log" && chown munge:munge "$d/log/munged.log"
  local sock=$d/munge/munge.socket
  setpriv --reuid=munge --regid=munge --init-groups \
    munged --foreground --socket="$sock" --key-file="$d/munge-key/munge.key" \
    --log-file="$d/log/munged.log" --pid-file="$d/munge/munged.pid" \
    --seed-file="$d/munge/munged.seed" > "$d/log/munged.out" 2>&1 &
  CLUSTER_PIDS+=($!)
  local i
  for i in $(seq 50); do [ -S "$sock" ] && break; sleep 0.2; done
  [ -S "$sock" ] || { cluster_logs; cluster_skip "munged did not start (its log is above)"; }

  local host cpus mem
  host=$(hostname -s)
  cpus=$(nproc)
  mem=$(awk '/^MemTotal:/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)
  cat > "$d/slurm.conf" << EOF
# One-node cluster of ${CLUSTER_NAME:-armctl}: every path under $d.
ClusterName=armctltest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$(cluster_free_port)
SlurmdPort=$(cluster_free_port)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sock
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool
SlurmctldPidFile=$d/slurmctld.pid
SlurmdPidFile=$d/slurmd.pid
SlurmctldLogFile=$d/log/slurmctld.log
SlurmdLogFile=$d/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SlurmdParameters=config_overrides
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF=$d/slurm.conf
  slurmctld -D -c -f "$SLURM_CONF" > "$d/log/slurmctld.out" 2>&1 &
  CLUSTER_PIDS+=($!)
  slurmd -D -f "$SLURM_CONF" > "$d/log/slurmd.out" 2>&1 &
  CLUSTER_PIDS+=($!)
  local state='' pid
  for i in $(seq 150); do
    state=$(sinfo -h -n "$host" -o %T 2> /dev/null || true)
    [ "$state" = idle ] && break
    for pid in "${CLUSTER_PIDS[@]}"; do
      kill -0 "$pid" 2> /dev/null || { cluster_logs; cluster_skip "a Slurm or munge daemon exited at start (logs above)"; }
    done
    sleep 0.2
  done
  if [ "$state" != idle ]; then
    cluster_logs
    cluster_skip "slurmctld and slurmd did not bring node $host up within 30 s (state: ${state:-none}; logs above)"
  fi
  echo "Slurm $(sinfo --version | cut -d' ' -f2) one-node cluster up: node $host, $cpus CPUs, ${mem} MB, in $d"
}

cluster_stop() {
  local id pid i
  if [ -n "${SLURM_CONF:-}" ] && [ "${#CLUSTER_PIDS[@]}" -ge 2 ]; then
    # Only this cluster's jobs: its slurmctld knows no others.
    for id in $(squeue -h -o %A 2> /dev/null | sort -u); do scancel "$id" 2> /dev/null || true; done
    for i in $(seq 50); do
      [ -z "$(squeue -h -o %A 2> /dev/null)" ] && break
      sleep 0.2
    done
  fi
  # slurmd, then slurmctld, then munged: the reverse of their start.
  for ((i = ${#CLUSTER_PIDS[@]} - 1; i >= 0; i--)); do
    pid=${CLUSTER_PIDS[i]}
    kill "$pid" 2> /dev/null || continue
    for _ in $(seq 50); do kill -0 "$pid" 2> /dev/null || break; sleep 0.2; done
    kill -0 "$pid" 2> /dev/null && kill -9 "$pid" 2> /dev/null
    wait "$pid" 2> /dev/null || true
  done
  CLUSTER_PIDS=()
  if [ -n "$CLUSTER_DIR" ] && [ "${CLUSTER_KEEP:-0}" != 1 ]; then
    rm -rf "$CLUSTER_DIR"
  fi
}
