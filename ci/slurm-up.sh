#!/usr/bin/env bash
# Starts a single-node SLURM cluster on this machine, for the SLURM executor's tests and
# benchmark: Debian's slurm-wlm (22.05) and munge, plus slurmdbd on a local MariaDB so that
# `sacct` answers as on a production cluster. One node (this host, 2 CPUs), one partition
# (`debug`, the default). The daemons are started directly (no systemd needed).
#
# Idempotent: a second run finds the packages installed, the configuration unchanged and every
# daemon answering, and changes nothing. A changed configuration restarts the daemons that
# read it. Needs root. Logs: /var/log/slurm/, /var/log/mysql/ (see `ci/slurm-down.sh` to stop).
set -euo pipefail

if [ "$(id -u)" -ne 0 ]; then
  echo "ci/slurm-up.sh: must run as root (it installs packages and starts daemons)" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive

log() { echo "slurm-up: $*"; }
die() {
  echo "slurm-up: error: $*" >&2
  for f in /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log /var/log/slurm/slurmdbd.log; do
    [ -f "$f" ] && { echo "--- last lines of $f" >&2; tail -n 15 "$f" >&2; }
  done
  exit 1
}
# Waits up to $1 seconds for the command in the remaining arguments to succeed (each probe
# must bound itself: a SLURM client retries a dead controller for a long time, hence `timeout`).
wait_for() {
  local deadline=$((SECONDS + $1))
  shift
  while [ "$SECONDS" -lt "$deadline" ]; do
    if "$@" >/dev/null 2>&1; then return 0; fi
    sleep 0.2
  done
  return 1
}
# Whether the process whose pid is in file $1 is alive.
alive() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

# --- packages -------------------------------------------------------------------------------
PACKAGES=(slurm-wlm munge slurmdbd mariadb-server)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  log "installing ${missing[*]}"
  # A stale package list is the usual reason an install fails; refresh once and retry.
  apt-get install -y -q --no-install-recommends "${missing[@]}" >/tmp/slurm-up-apt.log 2>&1 \
    || { apt-get update -q >>/tmp/slurm-up-apt.log 2>&1 \
      && apt-get install -y -q --no-install-recommends "${missing[@]}" >>/tmp/slurm-up-apt.log 2>&1; } \
    || { tail -n 20 /tmp/slurm-up-apt.log >&2; die "apt-get install ${missing[*]} failed"; }
fi

HOST=$(hostname -s)
# slurmctld and slurmd find each other by this name.
getent hosts "$HOST" >/dev/null || echo "127.0.0.1 $HOST" >>/etc/hosts
CPUS=$(nproc)
[ "$CPUS" -gt 2 ] && CPUS=2
MEM_MB=$(awk '/MemTotal/ {print int($2 / 1024)}' /proc/meminfo)
# What the node offers jobs: half the machine's memory, at most 4 GiB (a --mem beyond it is
# refused at submission, which the tests rely on being a clear error).
NODE_MEM=$((MEM_MB / 2))
[ "$NODE_MEM" -gt 4096 ] && NODE_MEM=4096

mkdir -p /etc/slurm /var/lib/slurm/slurmctld /var/lib/slurm/slurmd /var/log/slurm /run/munge
chown slurm:slurm /var/lib/slurm/slurmctld /var/log/slurm
chown munge:munge /run/munge

# Writes stdin to $1 (mode 644) if it differs; returns 0 when it changed the file.
install_if_changed() {
  local path=$1 tmp
  tmp=$(mktemp)
  cat >"$tmp"
  chmod 644 "$tmp"
  if [ -f "$path" ] && cmp -s "$tmp" "$path"; then
    rm -f "$tmp"
    return 1
  fi
  mv "$tmp" "$path"
  return 0
}

# Two stand-in GPUs, so that `resources: {gpus: N}` (sbatch --gres=gpu:N) is scheduled, counted
# and handed to the job (CUDA_VISIBLE_DEVICES) as on a GPU node. SLURM's gres plugin needs one
# device file per GPU; character devices with the NVIDIA major number (195) stand in for them
# (nothing opens them). A container without CAP_MKNOD gets a cluster without GPUs, and the GPU
# test says so.
GPUS=0
for i in 0 1; do
  [ -c /dev/pipeline-gpu$i ] || mknod /dev/pipeline-gpu$i c 195 $i 2>/dev/null || true
done
[ -c /dev/pipeline-gpu0 ] && [ -c /dev/pipeline-gpu1 ] && GPUS=2
if [ "$GPUS" -gt 0 ]; then
  GRES_NODE=" Gres=gpu:$GPUS"
  GRES_TYPES=$'GresTypes=gpu\nAccountingStorageTRES=gres/gpu'
else
  GRES_NODE=""
  GRES_TYPES="# No GPUs: mknod is not allowed here."
fi

changed_conf=0
if [ "$GPUS" -gt 0 ]; then
  install_if_changed /etc/slurm/gres.conf <<EOF && changed_conf=1
# Written by ci/slurm-up.sh: stand-in GPUs (see the comment there).
NodeName=$HOST Name=gpu File=/dev/pipeline-gpu[0-1]
EOF
fi
install_if_changed /etc/slurm/slurm.conf <<EOF && changed_conf=1
# Written by ci/slurm-up.sh: a single-node cluster for pipeline's SLURM tests.
ClusterName=pipeline
SlurmctldHost=$HOST
SlurmUser=slurm
AuthType=auth/munge
StateSaveLocation=/var/lib/slurm/slurmctld
SlurmdSpoolDir=/var/lib/slurm/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
# No cgroups in this container: track processes by parent pid, no task containment.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
# A job that asks for no memory gets its CPU's share (not the whole node, which would let
# only one job run at a time).
DefMemPerCPU=$((NODE_MEM / CPUS))
SchedulerType=sched/backfill
# Poll memory use so that a job over its --mem is killed (state OUT_OF_MEMORY).
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=task=1
JobAcctGatherParams=OverMemoryKill
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=localhost
# Quick time-limit kills for the tests (SIGTERM, then SIGKILL 2 s later).
KillWait=2
OverTimeLimit=0
MinJobAge=300
ReturnToService=2
SlurmdTimeout=60
MpiDefault=none
MailProg=/bin/true
$GRES_TYPES
NodeName=$HOST CPUs=$CPUS RealMemory=$NODE_MEM$GRES_NODE State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF

chmod 644 /etc/slurm/slurm.conf

changed_dbd=0
install_if_changed /etc/slurm/slurmdbd.conf <<EOF && changed_dbd=1
# Written by ci/slurm-up.sh: accounting for the single-node test cluster (so sacct answers).
AuthType=auth/munge
DbdHost=localhost
SlurmUser=slurm
PidFile=/run/slurmdbd.pid
LogFile=/var/log/slurm/slurmdbd.log
StorageType=accounting_storage/mysql
StorageHost=localhost
StorageLoc=slurm_acct_db
StorageUser=slurm
StoragePass=slurm-ci-only
EOF
chown slurm:slurm /etc/slurm/slurmdbd.conf
chmod 600 /etc/slurm/slurmdbd.conf

# --- munge ----------------------------------------------------------------------------------
if [ ! -s /etc/munge/munge.key ]; then
  log "creating the munge key"
  mungekey --create --keyfile=/etc/munge/munge.key
  chown munge:munge /etc/munge/munge.key
  chmod 400 /etc/munge/munge.key
fi
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  log "starting munged"
  runuser -u munge -- /usr/sbin/munged --force
  wait_for 10 sh -c 'munge -n | unmunge' || die "munged does not answer"
fi

# --- MariaDB and slurmdbd -------------------------------------------------------------------
if ! mysqladmin ping >/dev/null 2>&1; then
  log "starting MariaDB"
  mkdir -p /run/mysqld
  chown mysql:mysql /run/mysqld
  [ -d /var/lib/mysql/mysql ] || mariadb-install-db --user=mysql >/dev/null
  (setsid mariadbd-safe --user=mysql >/dev/null 2>&1 &)
  wait_for 60 mysqladmin ping || die "MariaDB did not start (see /var/log/mysql/)"
fi
mysql -e "CREATE USER IF NOT EXISTS 'slurm'@'localhost' IDENTIFIED BY 'slurm-ci-only';
          GRANT ALL ON slurm_acct_db.* TO 'slurm'@'localhost'; FLUSH PRIVILEGES;"

if [ "$changed_dbd" = 1 ] && alive /run/slurmdbd.pid; then
  log "configuration changed: restarting slurmdbd"
  kill "$(cat /run/slurmdbd.pid)"
  # shellcheck disable=SC2016 # the inner shell expands it, at each probe
  wait_for 20 sh -c '! kill -0 $(cat /run/slurmdbd.pid) 2>/dev/null' || true
fi
if ! alive /run/slurmdbd.pid; then
  log "starting slurmdbd"
  /usr/sbin/slurmdbd
  wait_for 30 timeout 5 sacctmgr -n list cluster || die "slurmdbd does not answer"
fi
if ! timeout 10 sacctmgr -n -P list cluster format=cluster | grep -qx pipeline; then
  timeout 10 sacctmgr -i add cluster pipeline >/dev/null
fi

# --- slurmctld and slurmd -------------------------------------------------------------------
if [ "$changed_conf" = 1 ]; then
  for d in slurmctld slurmd; do
    if alive /run/$d.pid; then
      log "configuration changed: restarting $d"
      kill "$(cat /run/$d.pid)"
      wait_for 20 sh -c "! kill -0 \$(cat /run/$d.pid) 2>/dev/null" || true
    fi
  done
fi
if ! alive /run/slurmctld.pid; then
  log "starting slurmctld"
  /usr/sbin/slurmctld
fi
if ! alive /run/slurmd.pid; then
  log "starting slurmd"
  /usr/sbin/slurmd
fi
wait_for 30 timeout 5 sinfo -h || die "slurmctld does not answer sinfo"

# A node left down or drained by an earlier run (a daemon killed, a changed configuration)
# is returned to service.
state() { timeout 5 sinfo -h -n "$HOST" -o %T 2>/dev/null | head -n1; }
node_ready() { case "$(state)" in idle* | mixed* | allocated* | completing*) return 0 ;; *) return 1 ;; esac; }
if ! wait_for 30 node_ready; then
  timeout 5 scontrol update nodename="$HOST" state=resume >/dev/null 2>&1 || true
  wait_for 30 node_ready || die "node $HOST is $(state), not idle"
fi

# Smoke test: a job runs and accounting records it.
out=$(timeout 60 srun -N1 -n1 -t 1 echo slurm-ok 2>&1) || die "srun failed: $out"
[ "$out" = slurm-ok ] || die "srun printed: $out"
log "cluster up: node $HOST ($CPUS CPUs, $NODE_MEM MB, $GPUS GPUs), partition debug; $(sinfo -V)"
