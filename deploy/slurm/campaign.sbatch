#!/bin/bash
# A prox-mc campaign spread over a Slurm job array: array task K flies shard K of N
# (N = the array size). Every attempt runs the same command, `prox-mc run --resume`,
# which starts the shard, continues it after a preemption or a time limit, or does
# nothing if it is complete (and refuses, exit 2, if the campaign file changed since).
#
# Signals (tests/slurm/run.sh runs each under a one-node Slurm):
# - 120 s before the time limit Slurm sends SIGUSR1 to this shell (--signal=B:USR1@120).
#   It passes SIGTERM to prox-mc, which keeps what is complete and exits 5, and requeues
#   the task, which resumes its shard. By hand: scancel --batch --signal=USR1 JOB_K.
# - A preemption (PreemptMode=REQUEUE) or `scontrol requeue` sends SIGTERM: prox-mc
#   keeps what is complete and exits 5, and Slurm itself requeues the task (--requeue).
# - `scancel` sends SIGTERM too: prox-mc keeps what is complete and the task stays
#   cancelled; `--resume` (or submitting the array again) continues it later. The
#   warning is USR1, not TERM, so that a cancel does not put the task back in the queue.
# A plain `scancel --signal=TERM` reaches neither this shell nor prox-mc (Slurm sends it
# to job steps, and this script runs none): use --batch or --full.
#
# Merge the shards when every task has finished:
#
#   jid=$(sbatch --parsable deploy/slurm/campaign.sbatch)
#   sbatch --dependency=afterok:$jid --wrap \
#     "prox-mc merge results/robustness/shard-*-of-4 --out results/robustness/merged"
#
# N may be at most the campaign's number of 256-run chunks (robustness.yaml: 1000 runs,
# 4 chunks, so --array=0-3). Environment: CAMPAIGN (default campaigns/robustness.yaml),
# OUT (default results/robustness), PROX_MC (the binary, default prox-mc on PATH). The
# output directory must be on a file system every node sees. The default build targets
# x86-64-v3 (AVX2; README, "Build profile and CI"): on older nodes prox-mc exits 4 and
# says how to rebuild.
#SBATCH --job-name=prox-mc
#SBATCH --array=0-3
#SBATCH --cpus-per-task=8
#SBATCH --mem=1G
#SBATCH --time=12:00:00
#SBATCH --signal=B:USR1@120
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=prox-mc-%A_%a.log
set -euo pipefail

campaign="${CAMPAIGN:-campaigns/robustness.yaml}"
out="${OUT:-results/robustness}"
bin="${PROX_MC:-prox-mc}"
k="${SLURM_ARRAY_TASK_ID:?run this under sbatch}"
# Task ids must be 0..N-1 (--array=0-3): the shard index counts from 0.
n="${SLURM_ARRAY_TASK_COUNT:?run this under sbatch}"
dir="$out/shard-$k-of-$n"
export RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"

# prox-mc runs in the background so that this shell can pass Slurm's early warning
# (SIGUSR1, --signal=B:USR1@120) on as SIGTERM: prox-mc then keeps what is complete and
# exits 5. SIGTERM itself (scancel, preemption) reaches prox-mc from Slurm directly and is
# passed on too (for `scancel --batch --signal=TERM`); a second SIGTERM makes prox-mc exit
# 5 at once, keeping every committed chunk.
# The traps are set before prox-mc starts (USR1 would otherwise end this shell), and a
# `wait` cut short by a trapped signal is waited again, until prox-mc's own exit code.
pid=""
requeue=0
trapped=0
trap 'trapped=1; requeue=1; [ -z "$pid" ] || kill -TERM "$pid" 2>/dev/null' USR1
trap 'trapped=1; [ -z "$pid" ] || kill -TERM "$pid" 2>/dev/null' TERM INT
"$bin" run "$campaign" --shard "$k/$n" --out "$dir" --quiet --resume &
pid=$!
while :; do
  trapped=0
  code=0
  wait "$pid" || code=$?
  # a wait cut short by a trap returns 128 + the signal; prox-mc's own codes are 0-5
  if [ "$trapped" = 0 ] || [ "$code" -le 128 ]; then break; fi
done
case "$code" in
  0 | 1) exit 0 ;; # done; gates are judged on the merged result, not on a slice
  5)               # interrupted: what is complete is kept
    if [ "$requeue" = 1 ] && [ -n "${SLURM_JOB_ID:-}" ]; then
      # the time limit is near: back in the queue, to resume the shard
      scontrol requeue "${SLURM_ARRAY_JOB_ID:-$SLURM_JOB_ID}_${k}" \
        || echo "prox-mc task $k: scontrol requeue failed; resubmit the array to resume" >&2
    fi
    exit 5 ;;
  *) exit "$code" ;;
esac
