#!/usr/bin/env bash
# The gpu_window preset in one command: ACT and focal_cvae at the cpu preset's sizes, trained side by side
# on one GPU and evaluated in async envs, for a window of about 15 minutes (one H100, 16 CPU cores).
#
#   bash scripts/gpu_window.sh [--work-dir DIR] [--output DIR]
#   bash scripts/gpu_window.sh --preset smoke --contenders act focal_cvae --scenes normal --seeds 1000  # CPU dry run
#
# Options: --preset NAME (default gpu_window), --work-dir DIR (default outputs/bench/<preset>), --output DIR
# (default: lerobot-focal-bench's), --contenders NAME..., --scenes NAME..., --seeds N..., --skip-measurements.
# Phases, each a `lerobot-focal-bench` run on the same work dir (its status.json is shared safely):
#   1. data: the demonstrations, the held-out ones and the dataset views (`--only '[rv]*'`).
#   2. one process per contender, all started together: train -> evaluate -> held-out error
#      (`--contenders C --only '*/C[/@]*'`); the GPU is shared, and the first to finish evaluates on the
#      cores while the other still trains. Their output goes to <work-dir>/logs/gpu_window_<C>.log.
#   3. cost and attention measurements, alone so that timings do not share the machine, then results.md,
#      results.json and plots (`--only 'measure/*'`, or `--report-only` with --skip-measurements).
# Started again with the same arguments it resumes: finished stages are skipped, an interrupted
# lerobot-train continues from its last checkpoint. Every phase prints its wall time.
# LEROBOT_FOCAL_BENCH names the bench command (default lerobot-focal-bench; the tests put a stand-in there).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

usage() { sed -n '2,19p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
die() { echo "gpu_window.sh: error: $*" >&2; exit 2; }

preset=gpu_window
work=""
output=()
contenders=()
scenes=()
seeds=()
measure=(--only 'measure/*')
while [ "$#" -gt 0 ]; do
  case "$1" in
    --preset) [ "$#" -ge 2 ] || die "--preset needs a value"; preset="$2"; shift 2 ;;
    --work-dir) [ "$#" -ge 2 ] || die "--work-dir needs a value"; work="$2"; shift 2 ;;
    --output) [ "$#" -ge 2 ] || die "--output needs a value"; output=(--output "$2"); shift 2 ;;
    --contenders)
      shift
      while [ "$#" -gt 0 ] && [[ "$1" != --* ]]; do contenders+=("$1"); shift; done
      [ "${#contenders[@]}" -gt 0 ] || die "--contenders needs at least one name" ;;
    --scenes)
      shift
      while [ "$#" -gt 0 ] && [[ "$1" != --* ]]; do scenes+=("$1"); shift; done
      [ "${#scenes[@]}" -gt 0 ] || die "--scenes needs at least one name" ;;
    --seeds)
      shift
      while [ "$#" -gt 0 ] && [[ "$1" != --* ]]; do seeds+=("$1"); shift; done
      [ "${#seeds[@]}" -gt 0 ] || die "--seeds needs at least one seed" ;;
    --skip-measurements) measure=(--skip-measurements --report-only); shift ;;
    -h | --help) usage; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done

# Relative paths are the caller's, though the phases run from the repository root.
if [ -n "$work" ]; then work="$(realpath -m "$work")"; fi
if [ "${#output[@]}" -gt 0 ]; then output=(--output "$(realpath -m "${output[1]}")"); fi
source "$ROOT/scripts/setup.sh"
cd "$ROOT"
bench="${LEROBOT_FOCAL_BENCH:-lerobot-focal-bench}"
work="${work:-outputs/bench/$preset}"

# The preset's contenders, and a clear refusal before any work when it trains on a GPU this machine lacks.
info="$(python - "$preset" <<'EOF'
import sys

from lerobot_focal.bench.presets import PRESETS

name = sys.argv[1]
if name not in PRESETS:
    sys.exit(f"gpu_window.sh: error: --preset must be one of {list(PRESETS)}. Got {name!r}.")
preset = PRESETS[name]
if preset.device == "cuda":
    import torch

    if not torch.cuda.is_available():
        sys.exit(
            f"gpu_window.sh: error: preset {name!r} trains on cuda, but torch sees no GPU here. "
            "For a dry run on the CPU: --preset smoke --contenders act focal_cvae --scenes normal"
        )
    print(f"gpu_window: GPU {torch.cuda.get_device_name()}", file=sys.stderr)
print(*preset.contenders)
EOF
)" || exit 2
if [ "${#contenders[@]}" -eq 0 ]; then read -r -a contenders <<<"$info"; fi

base=(--preset "$preset" --work-dir "$work")
if [ "${#scenes[@]}" -gt 0 ]; then base+=(--scenes "${scenes[@]}"); fi
if [ "${#seeds[@]}" -gt 0 ]; then base+=(--seeds "${seeds[@]}"); fi
common=("${base[@]}" --contenders "${contenders[@]}")
mkdir -p "$work/logs"
echo "gpu_window: preset $preset, contenders ${contenders[*]}, $(getconf _NPROCESSORS_ONLN) CPU cores, work dir $work"
start=$SECONDS
failed=0

# 1. Data. The first two phases write their partial reports under the work dir, not to --output.
t=$SECONDS
"$bench" "${common[@]}" --only '[rv]*' --output "$work/phase-reports/data" || failed=1
echo "gpu_window: data (demonstrations, held-out demonstrations, views) in $((SECONDS - t)) s"

# 2. One pipeline per contender, side by side.
t=$SECONDS
pids=()
for contender in "${contenders[@]}"; do
  (
    begin=$SECONDS
    log="$work/logs/gpu_window_$contender.log"
    if "$bench" "${base[@]}" --contenders "$contender" --only "*/${contender}[/@]*" \
      --output "$work/phase-reports/$contender" >"$log" 2>&1; then
      echo "gpu_window: $contender trained, evaluated and scored in $((SECONDS - begin)) s"
    else
      code=$?
      echo "gpu_window: $contender's pipeline failed (exit $code) after $((SECONDS - begin)) s; see $log" >&2
      exit "$code"
    fi
  ) &
  pids+=($!)
done
for pid in "${pids[@]}"; do wait "$pid" || failed=1; done
echo "gpu_window: pipelines (train -> eval -> held-out error, side by side) in $((SECONDS - t)) s"

# 3. Measurements on a quiet machine, then the report.
t=$SECONDS
"$bench" "${common[@]}" "${measure[@]}" "${output[@]}" || failed=1
echo "gpu_window: measurements and report in $((SECONDS - t)) s"
echo "gpu_window: total $((SECONDS - start)) s"
exit "$failed"
