#!/usr/bin/env bash
# The Slurm job array of deploy/slurm/campaign.sbatch, run under a real Slurm (issue 23):
# a one-node cluster on localhost (munged, slurmctld and slurmd started here, as root),
# a 3-task array over a short copy of robustness.yaml in which task 1 gets the time-limit
# warning (SIGUSR1 to the batch shell) and task 0 is preempted (`scontrol requeue`) in
# mid-campaign: each must exit 5, be requeued, resume and complete. The merge of the
# three shards must be byte-identical to one `prox-mc run`; the same array submitted again
# must exit 0 in every task without flying anything; and an array cancelled by `scancel`
# must stay cancelled, keeping its committed chunks.
#
#   bash tests/slurm/run.sh [PROX_MC]     # default: $CARGO_TARGET_DIR/debug/prox-mc
#
# It installs slurm-wlm and munge from Debian's packages when they are missing (and fails,
# in one line, when they cannot be installed: a scale-out that is not tested is not
# passed). Every daemon it starts is stopped by PID on any exit, every wait is bounded,
# and a scheduler that does not come up fails with its logs printed. README,
# "Overnight-proof campaigns".
set -euo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
bin="${1:-${CARGO_TARGET_DIR:-$repo/target}/debug/prox-mc}"
[ -x "$bin" ] || { echo "slurm test: no prox-mc binary at $bin (build it first: cargo build --locked)" >&2; exit 1; }
bin="$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin")"
t0=$SECONDS

say() { echo "slurm test [$((SECONDS - t0)) s]: $*"; }
die() { echo "slurm test FAILED: $*" >&2; exit 1; }

[ "$(id -u)" = 0 ] || { echo "slurm test: must run as root (it starts slurmd, which runs jobs as their user)" >&2; exit 1; }

# --- packages ---------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  say "installing slurm-wlm and munge from Debian's packages"
  # no service of the packages is started by the install (Debian's policy-rc.d): this test
  # starts its own daemons
  policy=""
  if [ ! -e /usr/sbin/policy-rc.d ]; then
    printf '#!/bin/sh\nexit 101\n' >/usr/sbin/policy-rc.d && chmod +x /usr/sbin/policy-rc.d && policy=/usr/sbin/policy-rc.d
  fi
  installed=0
  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    slurm-wlm munge; } >/tmp/prox-mc-slurm-apt.log 2>&1 && installed=1
  [ -z "$policy" ] || rm -f "$policy"
  if [ "$installed" = 0 ]; then
    echo "slurm test: slurm-wlm and munge could not be installed from Debian's packages (see /tmp/prox-mc-slurm-apt.log): the Slurm test cannot run" >&2
    exit 1
  fi
fi

# --- a one-node cluster -----------------------------------------------------------------
work="$(mktemp -d /tmp/prox-mc-slurm.XXXXXX)"
pids=()
# the PIDs of the jobs' processes (slurmstepd, the batch shells run from the spool and
# prox-mc) with a file under $work open: they are not children of this shell
ours() {
  local p fd
  for p in /proc/[0-9]*; do
    case "$({ tr '\0' ' ' <"$p/cmdline"; } 2>/dev/null)" in
      slurmstepd* | "$bin "* | *"$work/spool/"*) ;; # the steps, prox-mc, the batch shells
      *) continue ;;
    esac
    for fd in "$p"/fd/*; do
      case "$(readlink "$fd" 2>/dev/null)" in
        "$work"/*) echo "${p#/proc/}"; break ;;
      esac
    done
  done
}
cleanup() {
  local code=$?
  set +e
  if [ -n "${SLURM_CONF:-}" ] && [ -f "$SLURM_CONF" ]; then
    scancel --quiet --full --user=root 2>/dev/null
    for _ in $(seq 1 30); do # bounded: 30 s for the jobs to end
      [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
      sleep 1
    done
  fi
  # slurmstepd and the jobs' processes outlive slurmd: wait for those with a file of this
  # test open (bounded), then kill what is left of them
  for _ in $(seq 1 20); do
    [ -z "$(ours)" ] && break
    sleep 0.5
  done
  for pid in $(ours); do kill -KILL "$pid" 2>/dev/null; done
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    kill -TERM "${pids[i]}" 2>/dev/null
  done
  for pid in "${pids[@]}"; do
    for _ in $(seq 1 20); do kill -0 "$pid" 2>/dev/null || break; sleep 0.5; done
    kill -KILL "$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
  done
  if [ "$code" -ne 0 ]; then
    echo "--- slurmctld.log (last 40 lines)" >&2; tail -n 40 "$work/slurmctld.log" >&2 2>/dev/null
    echo "--- slurmd.log (last 40 lines)" >&2; tail -n 40 "$work/slurmd.log" >&2 2>/dev/null
    echo "--- munged.log (last 10 lines)" >&2; tail -n 10 "$work/munged.log" >&2 2>/dev/null
    for log in "$work"/run/prox-mc-*.log; do
      [ -f "$log" ] && { echo "--- $(basename "$log")" >&2; cat "$log" >&2; }
    done
    echo "slurm test: kept $work for inspection" >&2
  else
    rm -rf "$work"
  fi
  exit "$code"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

mkdir -p "$work/state" "$work/spool" "$work/munge" "$work/run"
node="$(hostname -s)"
cpus="$(nproc)"
mem_mb=$(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2))

# munge: a key of this test's own, a socket of its own (no system munged is touched)
mkdir -p "$work/munge-key"
chmod 700 "$work/munge-key"
chmod 755 "$work/munge"
dd if=/dev/urandom of="$work/munge-key/munge.key" bs=1024 count=1 status=none
chmod 600 "$work/munge-key/munge.key"
munged --foreground --force --key-file="$work/munge-key/munge.key" --socket="$work/munge/munge.socket" \
  --pid-file="$work/munge-key/munged.pid" --log-file="$work/munged.log" --seed-file="$work/munge-key/munged.seed" \
  >>"$work/munged.log" 2>&1 &
pids+=($!)

cat >"$work/slurm.conf" <<EOF
ClusterName=proxmc
SlurmctldHost=$node(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
# a requeued job waits cred_expire seconds before it starts again (default 120 s)
AuthInfo=socket=$work/munge/munge.socket,cred_expire=20
CredType=cred/munge
SlurmctldPort=16817
SlurmdPort=16818
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SwitchType=switch/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobRequeue=1
ReturnToService=2
MinJobAge=3600
KillWait=30
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=test Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$work/slurm.conf"

for _ in $(seq 1 20); do [ -S "$work/munge/munge.socket" ] && break; sleep 0.5; done
[ -S "$work/munge/munge.socket" ] || die "munged did not come up in 10 s"
slurmctld -D -f "$SLURM_CONF" >>"$work/slurmctld.log" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >>"$work/slurmd.log" 2>&1 &
pids+=($!)
state=""
for _ in $(seq 1 60); do # bounded: 60 s for the node to be idle
  state="$(sinfo -h -N -o %T 2>/dev/null || true)"
  [ "$state" = "idle" ] && break
  sleep 1
done
[ "$state" = "idle" ] || die "the node did not become idle in 60 s (sinfo: '${state:-no answer}')"
say "one-node cluster up: $node, $cpus CPUs"

# --- the campaign: robustness.yaml with 2048 runs (8 chunks: shards of 2, 3 and 3) and an
# 8 s horizon (2 s final window), so that the test stays short on two cores -------------
cd "$work/run"
mkdir campaigns
sed -e 's/^runs: 1000 /runs: 2048 /' -e 's/^  horizon_s: 40.0 /  horizon_s: 8.0 /' \
  -e 's/^  final_window_s: 10.0 /  final_window_s: 2.0 /' "$repo/campaigns/robustness.yaml" >campaigns/robustness.yaml
for line in '^runs: 2048 ' '^  horizon_s: 8.0 ' '^  final_window_s: 2.0 '; do
  grep -q "$line" campaigns/robustness.yaml || die "robustness.yaml no longer has the line this test edits to '$line'"
done
export CAMPAIGN="$work/run/campaigns/robustness.yaml" OUT="$work/run/out" PROX_MC="$bin"

# the job state and exit code of array task $1 of job $2 (from slurmctld's memory:
# MinJobAge keeps finished jobs for an hour)
field() { scontrol show job "$2_$1" 2>/dev/null | tr ' ' '\n' | sed -n "s/^$3=//p" | head -n 1; }
# wait (bounded by $2 s) until no task of job $1 is pending or running
wait_job() {
  local left
  for _ in $(seq 1 "$2"); do
    left="$(squeue -h -j "$1" -o %i 2>/dev/null || true)"
    [ -z "$left" ] && return 0
    sleep 1
  done
  die "job $1 still had tasks after $2 s: $(squeue -h -j "$1" -o '%i %T %r' | tr '\n' ';')"
}

# The shipped script, unchanged; only what the test's node cannot give is overridden on
# the command line: one CPU per task (the script asks for 8) and three tasks.
submit() { sbatch --parsable --array=0-2 --cpus-per-task=1 "$repo/deploy/slurm/campaign.sbatch"; }
# wait (bounded: 60 s) until task $1's shard has committed a chunk, and check it runs
committed() {
  local parts="$OUT/shard-$1-of-3/.runs.parquet.parts/state.json"
  for _ in $(seq 1 300); do
    if [ -f "$parts" ] && grep -q '"sha256"' "$parts"; then break; fi
    sleep 0.2
  done
  grep -q '"sha256"' "$parts" 2>/dev/null || die "task $1 committed no chunk in 60 s"
  [ "$(field "$1" "$2" JobState)" = RUNNING ] || die "task $1 is $(field "$1" "$2" JobState), not running, when it should be interrupted"
}
# "resumed runs of the shard's runs", from task $1's manifest.json
resumed() {
  python3 -c 'import json, sys; m = json.load(open(sys.argv[1])); print(m["resumed_runs"], m["run_range"][1] - m["run_range"][0])' \
    "$OUT/shard-$1-of-3/manifest.json"
}

say "submitting campaign.sbatch as a 3-task array"
jid="$(submit)"
# task 1: the time-limit warning, what --signal=B:USR1@120 sends to the batch shell
committed 1 "$jid"
say "task 1 has committed a chunk: scancel --batch --signal=USR1 ${jid}_1 (the time-limit warning)"
scancel --batch --signal=USR1 "${jid}_1"
# task 0: a preemption that requeues (what PreemptMode=REQUEUE does): SIGTERM to every process
committed 0 "$jid"
say "task 0 has committed a chunk: scontrol requeue ${jid}_0 (a preemption)"
scontrol requeue "${jid}_0"
wait_job "$jid" 600
for k in 0 1 2; do
  [ "$(field "$k" "$jid" JobState)" = COMPLETED ] || die "task $k ended $(field "$k" "$jid" JobState)"
  [ "$(field "$k" "$jid" ExitCode)" = "0:0" ] || die "task $k exit code $(field "$k" "$jid" ExitCode)"
done
for k in 0 1; do
  [ "$(field "$k" "$jid" Restarts)" = 1 ] || die "task $k was requeued $(field "$k" "$jid" Restarts) times, not once"
  read -r r of <<<"$(resumed "$k")"
  case "$r$of" in '' | *[!0-9]*) die "task $k's manifest has no resumed_runs/run_range: '$r' '$of'" ;; esac
  if [ "$r" -le 0 ] || [ "$r" -ge "$of" ]; then
    die "task $k resumed $r of $of runs: it should keep the chunks committed before the signal, and only those"
  fi
done
[ "$(field 2 "$jid" Restarts)" = 0 ] || die "task 2 was requeued"
grep -q "interrupted: [0-9]* of [0-9]* runs are complete and kept" "prox-mc-${jid}_1.log" \
  || die "task 1's log has no 'interrupted' line (prox-mc's exit 5)"
say "tasks 1 (time-limit warning) and 0 (preemption) exited 5, were requeued once, resumed $(resumed 1 | sed 's/ / of /') and $(resumed 0 | sed 's/ / of /') runs and completed; task 2 completed"

# the merge of the shards is byte-identical to one run on one machine
"$bin" merge "$OUT"/shard-*-of-3 --out "$work/run/merged" --no-plots >merge.txt 2>&1 || [ $? -eq 1 ] \
  || die "prox-mc merge failed: $(cat merge.txt)"
"$bin" run "$CAMPAIGN" --out "$work/run/single" --quiet --no-plots >single.txt 2>&1 || [ $? -eq 1 ] \
  || die "prox-mc run failed: $(cat single.txt)"
cmp "$work/run/merged/runs.parquet" "$work/run/single/runs.parquet" \
  || die "the merged runs.parquet differs from a single run's"
say "merged runs.parquet == single-machine runs.parquet ($(stat -c %s "$work/run/single/runs.parquet") bytes)"

# the same array again: every task sees its shard complete and exits 0, flying nothing
before="$(sha256sum "$OUT"/shard-*-of-3/runs.parquet)"
jid2="$(submit)"
wait_job "$jid2" 120
for k in 0 1 2; do
  [ "$(field "$k" "$jid2" JobState)" = COMPLETED ] || die "resubmitted task $k ended $(field "$k" "$jid2" JobState)"
  [ "$(field "$k" "$jid2" ExitCode)" = "0:0" ] || die "resubmitted task $k exit code $(field "$k" "$jid2" ExitCode)"
  grep -q "complete; nothing to resume" "prox-mc-${jid2}_$k.log" || die "resubmitted task $k did not find its shard complete"
done
[ "$(sha256sum "$OUT"/shard-*-of-3/runs.parquet)" = "$before" ] || die "a resubmitted task rewrote its shard"
say "resubmitted array: every task found its shard complete and exited 0"

# a user's scancel stops the campaign for good: no task is requeued, the committed
# chunks stay for a later --resume
export OUT="$work/run/cancelled"
jid3="$(submit)"
committed 0 "$jid3"
say "task 0 of a new array has committed a chunk: scancel $jid3 (a user's cancel)"
scancel "$jid3"
wait_job "$jid3" 120
for k in 0 1 2; do
  [ "$(field "$k" "$jid3" JobState)" = CANCELLED ] || die "cancelled task $k ended $(field "$k" "$jid3" JobState)"
  [ "$(field "$k" "$jid3" Restarts)" = 0 ] || die "cancelled task $k was requeued"
done
grep -q '"sha256"' "$OUT/shard-0-of-3/.runs.parquet.parts/state.json" || die "the cancel lost task 0's committed chunk"
say "a cancelled array stays cancelled, its committed chunks kept"
say "passed in $((SECONDS - t0)) s"
