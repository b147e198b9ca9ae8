#!/usr/bin/env bash
# Benchmark of the SLURM executor against the local one on this machine: the Fig. 9 matrix at
# ten times the paper's trials (examples/fig9-x10.yaml, 11,000 BIRL instances), executed
# (`run fig9_trial --force fig9_trial`, upstream stages cached) once by the local executor
# (-j = the node's CPUs) and then through SLURM in chunks of several sizes, in one scratch
# workspace. Prints wall times and the fitted overheads:
#
#   T_slurm(jobs) ~ T0 + c * jobs / slots     (slots: jobs SLURM runs at once = --max-jobs)
#   per job:      c            (queueing, scheduling, start of `pipeline worker`, per slot)
#   per instance: (T0 - T_local) / instances
#
# Needs a reachable cluster (`bash ci/slurm-up.sh`) and a release build. Usage:
#   bash examples/bench-slurm.sh [CHUNK ...]        (default chunks: 5500 1000 250 100)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${PIPELINE:-$PWD/target/release/pipeline}
[ -x "$BIN" ] || { echo "build first: cargo build --release" >&2; exit 2; }
timeout 20 sinfo -h >/dev/null || { echo "no SLURM cluster answers sinfo (bash ci/slurm-up.sh)" >&2; exit 2; }
CHUNKS=("$@")
[ ${#CHUNKS[@]} -gt 0 ] || CHUNKS=(5500 1000 250 100)
SLOTS=$(sinfo -h -o %C | head -n1 | awk -F/ '{print $4}')
N=11000

work=$(mktemp -d "${TMPDIR:-/tmp}/pipeline-bench-slurm.XXXXXX")
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/examples"
cp -r datasets "$work/"
cp examples/fig9-x10.yaml "$work/examples/"
F="$work/examples/fig9-x10.yaml"
"$BIN" -q run -f "$F" -j "$SLOTS" transitions

now() { date +%s.%N; }
measure() {
  local t0 t1
  t0=$(now)
  "$BIN" -q run -f "$F" fig9_trial --force fig9_trial "$@"
  t1=$(now)
  awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }'
}

echo "machine: $(nproc) CPUs, load $(cut -d' ' -f1-3 /proc/loadavg); cluster slots: $SLOTS; $(sinfo -V)"
t_local=$(measure -j "$SLOTS")
printf "%-28s %8s %10.1f s\n" "local -j $SLOTS" "-" "$t_local"
xs=() ys=()
for k in "${CHUNKS[@]}"; do
  jobs=$(( (N + k - 1) / k ))
  t=$(measure --executor slurm --max-jobs "$SLOTS" --chunk "$k")
  printf "%-28s %8s %10.1f s\n" "slurm --chunk $k" "$jobs jobs" "$t"
  xs+=("$(awk -v j="$jobs" -v s="$SLOTS" 'BEGIN { print j / s }')") ys+=("$t")
done
# Least squares of T on jobs/slots.
fit=$(paste <(printf "%s\n" "${xs[@]}") <(printf "%s\n" "${ys[@]}") | awk -v tl="$t_local" -v n="$N" '
  { sx += $1; sy += $2; sxx += $1 * $1; sxy += $1 * $2; m++ }
  END {
    c = (m * sxy - sx * sy) / (m * sxx - sx * sx); t0 = (sy - c * sx) / m;
    printf "per job: %.2f s of a slot; per instance: %.3f ms (T0 %.1f s vs local %.1f s)", c, (t0 - tl) * 1000 / n, t0, tl
  }')
echo "$fit"
