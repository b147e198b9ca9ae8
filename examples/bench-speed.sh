#!/usr/bin/env bash
# The paper pipeline's speed against a baseline binary, measured in the same run: both
# binaries run the same scenarios, interleaved (baseline, new, baseline, new, ...), each in its
# own scratch workspace (a copy of pipeline.yaml and datasets/; its store is that copy's
# artifacts/), so that load from other work on the machine falls on both alike. Prints wall
# and CPU (user + sys) medians with ranges, and the ratio new / baseline of the medians.
#
# Scenarios:
#   cold paper run      `pipeline run -j 2` into an empty store: all 1,940 instances, the
#                       eta sweep's 176 member stages (132 Table I runs) included
#   cold, no eta sweep  the same without the sweep: every stage but table1_sensitivity and
#                       report (1,764 instances); skipped for a baseline from before the
#                       sweep (its pipeline file lacks those stages)
#   cold, paper only    the pipeline file and datasets of commit 67cc74c (2026-12-13), the
#                       same for both binaries: the paper's own experiments (recognition,
#                       Table I, the 1,100 Fig. 9 trials, imitation, report; 1,114 instances)
#                       before the studies beyond the paper were added; the run the <= 2 s
#                       cold-run target was set on. Skipped when git cannot read that commit
#                       (a shallow clone)
#   no-op rerun         `pipeline run` with everything cached (replayed from the no-op record
#                       that the planned rerun before it wrote, where the binary has one)
#   status              `pipeline status` (likewise)
#   no-op, planned      the same with the no-op records removed first: the first rerun after
#   status, planned     any change, which plans in full (and writes the record)
#
# Usage: bash examples/bench-speed.sh BASELINE_BINARY [COLD_RUNS [WARM_RUNS]]
#   (defaults 3 and 15; the new binary is $PIPELINE or target/release/pipeline).
# Keep a baseline before changing anything: cp target/release/pipeline /tmp/pipeline-base
# A baseline from an older commit runs that commit's pipeline file and datasets: check the
# commit out (git worktree add /tmp/base-src COMMIT) and pass BASE_SRC=/tmp/base-src.
set -euo pipefail
cd "$(dirname "$0")/.."
NEW=${PIPELINE:-$PWD/target/release/pipeline}
BASE=${1:?usage: bash examples/bench-speed.sh BASELINE_BINARY [COLD_RUNS [WARM_RUNS]]}
COLD=${2:-3}
WARM=${3:-15}
for b in "$BASE" "$NEW"; do
  [ -x "$b" ] || { echo "not an executable: $b (build first: cargo build --release)" >&2; exit 2; }
done
NO_SWEEP=(trials discretize affordances recognition recognition_noise recognition_speed
  recognition_sensitivity more_trials more_discrete updated demonstrations imported transitions
  table1 undemonstrated experimentation_run experimentation fig7 fig9_trial fig9
  fig9_confusion_trial fig9_models imitate)

work=$(mktemp -d "${TMPDIR:-/tmp}/pipeline-bench-speed.XXXXXX")
trap 'rm -rf "$work"' EXIT

BASE_SRC=${BASE_SRC:-$PWD}
# The paper-only pipeline (see Scenarios), unpacked once from git.
PAPER_ONLY=67cc74c
if git cat-file -e "$PAPER_ONLY^{commit}" 2>/dev/null; then
  mkdir "$work/paper-only-src"
  git archive "$PAPER_ONLY" pipeline.yaml datasets | tar -x -C "$work/paper-only-src"
else
  echo "note: commit $PAPER_ONLY is not in this clone (shallow?): the paper-only scenario is skipped" >&2
fi
# fresh DIR VARIANT: an empty workspace with the pipeline file and datasets of VARIANT
# (base: $BASE_SRC; new: this checkout; paper-only: commit $PAPER_ONLY's)
fresh() {
  local src=$PWD
  [ "${2:-new}" = base ] && src=$BASE_SRC
  [ "${2:-new}" = paper-only ] && src=$work/paper-only-src
  rm -rf "$1"
  mkdir -p "$1"
  cp -r "$src/datasets" "$src/pipeline.yaml" "$1/"
}

# measure NAME BIN DIR ARGS...: appends "wall cpu" to $work/t-NAME (wall from the shell's
# microsecond clock: /usr/bin/time's %e has 10 ms steps; CPU from /usr/bin/time)
measure() {
  local name=$1 bin=$2 dir=$3 t0 t1
  shift 3
  t0=$EPOCHREALTIME
  (cd "$dir" && /usr/bin/time -f "%U %S" -o "$work/time" "$bin" -q "$@" >/dev/null 2>"$work/err") || {
    echo "\`$bin $*\` failed in $dir:" >&2
    cat "$work/err" >&2
    exit 1
  }
  t1=$EPOCHREALTIME
  awk -v a="$t0" -v b="$t1" '{ printf "%.4f %.4f\n", b - a, $1 + $2 }' "$work/time" >>"$work/t-$name"
}

# stat FILE COLUMN SCALE: "MEDIAN<tab>median (min–max)" of column 1 (wall s) or 2 (CPU s),
# times SCALE
stat() {
  sort -g -k"$2","$2" "$1" | awk -v c="$2" -v s="$3" '{ v[NR] = $c * s } END {
    m = (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2
    printf "%.6f\t%.1f (%.1f–%.1f)\n", m, m, v[1], v[NR] }'
}

# row SCENARIO UNIT SCALE: one table row each for wall and CPU
row() {
  local label=$1 unit=$2 scale=$3 col what mb sb mn sn
  [ -s "$work/t-base-$label" ] || return 0
  for col in 1 2; do
    what=$([ "$col" = 1 ] && echo wall || echo CPU)
    IFS=$'\t' read -r mb sb < <(stat "$work/t-base-$label" "$col" "$scale")
    IFS=$'\t' read -r mn sn < <(stat "$work/t-new-$label" "$col" "$scale")
    printf "| %-16s | %-4s | %-24s | %-24s | %5.2f |\n" "$label" "$what" "$sb $unit" "$sn $unit" \
      "$(awk -v a="$mn" -v b="$mb" 'BEGIN { print (b > 0) ? a / b : 0 }')"
  done
}

# The no-sweep scenario names stages that a baseline from before the sweep does not have.
NO_SWEEP_BOTH=yes
grep -q '^  table1_sensitivity:' "$BASE_SRC/pipeline.yaml" || {
  NO_SWEEP_BOTH=
  echo "note: the baseline's pipeline file has no eta sweep: the no-sweep scenario is skipped" >&2
}

echo "machine: $(nproc) CPUs, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "baseline: $BASE (pipeline file and datasets: $BASE_SRC)"
echo "new:      $NEW"

for ((i = 0; i < COLD; i++)); do
  for v in base new; do
    bin=$([ "$v" = base ] && echo "$BASE" || echo "$NEW")
    fresh "$work/$v-cold" "$v"
    measure "$v-cold" "$bin" "$work/$v-cold" run -j 2
    if [ -n "$NO_SWEEP_BOTH" ]; then
      fresh "$work/$v-cold" "$v"
      measure "$v-cold-no-sweep" "$bin" "$work/$v-cold" run -j 2 "${NO_SWEEP[@]}"
    fi
    if [ -d "$work/paper-only-src" ]; then
      fresh "$work/$v-cold" paper-only
      measure "$v-cold-paper-only" "$bin" "$work/$v-cold" run -j 2
    fi
  done
done

# Warm workspaces: one per binary (their code digests, hence their keys, differ).
for v in base new; do
  bin=$([ "$v" = base ] && echo "$BASE" || echo "$NEW")
  fresh "$work/$v-warm" "$v"
  (cd "$work/$v-warm" && "$bin" -q run -j 2)
done
# A file younger than two seconds is not trusted by its stat identity, so the results the
# warm-up just published would keep the first reruns from writing a no-op record.
sleep 2.5
for ((i = 0; i < WARM; i++)); do
  for v in base new; do
    bin=$([ "$v" = base ] && echo "$BASE" || echo "$NEW")
    rm -rf "$work/$v-warm/artifacts/noop"
    measure "$v-noop-planned" "$bin" "$work/$v-warm" run
    measure "$v-status-planned" "$bin" "$work/$v-warm" status
    measure "$v-noop" "$bin" "$work/$v-warm" run
    measure "$v-status" "$bin" "$work/$v-warm" status
  done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
echo
echo "| scenario         |      | baseline, median (range) | new, median (range)      | new/base |"
echo "|---|---|---|---|---|"
row cold s 1
row cold-no-sweep s 1
row cold-paper-only s 1
row noop ms 1000
row status ms 1000
row noop-planned ms 1000
row status-planned ms 1000
echo
echo "cold: $COLD runs each at -j 2 into an empty store; no-op and status: $WARM runs each."
