#!/usr/bin/env bash
# Stops the single-node SLURM cluster that ci/slurm-up.sh started (slurmd, slurmctld, slurmdbd,
# MariaDB, munged), each by the pid its daemon recorded. Packages and configuration stay;
# `bash ci/slurm-up.sh` starts it again. Needs root.
set -euo pipefail
if [ "$(id -u)" -ne 0 ]; then
  echo "ci/slurm-down.sh: must run as root" >&2
  exit 1
fi
stop() { # name pidfile
  if [ -s "$2" ] && kill -0 "$(cat "$2")" 2>/dev/null; then
    echo "slurm-down: stopping $1"
    kill "$(cat "$2")"
    for _ in $(seq 50); do kill -0 "$(cat "$2")" 2>/dev/null || return 0; sleep 0.2; done
    echo "slurm-down: $1 did not stop" >&2
  fi
}
stop slurmd /run/slurmd.pid
stop slurmctld /run/slurmctld.pid
stop slurmdbd /run/slurmdbd.pid
# mariadbd-safe restarts a killed server; a shutdown request ends both.
if command -v mysqladmin >/dev/null && mysqladmin ping >/dev/null 2>&1; then
  echo "slurm-down: stopping MariaDB"
  mysqladmin shutdown
fi
stop munged /run/munge/munged.pid
