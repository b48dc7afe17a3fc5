#!/usr/bin/env bash
# Installs, configures and starts a one-node Slurm cluster on this machine (node `localhost`,
# partition `debug`), for the tests and CI that submit jobs with sbatch. Debian/Ubuntu only (apt),
# run as root. Idempotent: when munge and both daemons answer, the node is usable and the config
# on disk is the one this script would write, it prints the status line and exits at once.
#
#   scripts/setup-slurm.sh             # install if missing, write config, start what is not running
#   scripts/setup-slurm.sh --restart   # rewrite the config, restart slurmctld and slurmd (jobs are kept)
#   SLURM_SETUP_RESTART=1 scripts/setup-slurm.sh   # same as --restart
#
# It owns /etc/slurm/slurm.conf (marked by the first line). A slurm.conf without that mark belongs
# to someone else: it is left alone unless --restart is given.
# Findings behind the settings (latencies, job states): docs/cluster.md.
set -euo pipefail
# Two callers at once (tests run in parallel) take turns: the second finds the cluster up. The
# lock is fd 9 of this script only: every daemon it starts gets `9>&-`, because a daemon that kept
# the descriptor would hold the lock for as long as it runs and the next caller would wait forever.
LOCK=/tmp/anybipe-setup-slurm.lock
LOCK_WAIT_S=${SLURM_SETUP_LOCK_WAIT_S:-300}
exec 9>"$LOCK"
if ! flock -w "$LOCK_WAIT_S" 9; then
  echo "setup-slurm: error: $LOCK is still locked after ${LOCK_WAIT_S} s; held by: $(fuser "$LOCK" 2>/dev/null || echo '?')" >&2
  exit 1
fi

CONF_DIR=/etc/slurm
CONF="$CONF_DIR/slurm.conf"
MARK="# written by anybipe scripts/setup-slurm.sh; rerun it rather than editing this file"
LOG_DIR=/var/log/slurm
SPOOL=/var/spool/slurm
NODE=localhost
PARTITION=debug
WAIT_S=${SLURM_SETUP_WAIT_S:-30}

restart=${SLURM_SETUP_RESTART:-0}
for arg in "$@"; do
  case "$arg" in
    --restart) restart=1 ;;
    -h|--help) sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "setup-slurm: unknown argument '$arg' (try --help)" >&2; exit 2 ;;
  esac
done

say() { echo "setup-slurm: $*" >&2; }
die() { echo "setup-slurm: error: $*" >&2; exit 1; }

[ "$(id -u)" = 0 ] || die "run as root (it installs packages and starts daemons), e.g. sudo $0"

# Systemd only manages the daemons when it is PID 1; in containers (CI, this VM) we start them
# ourselves.
use_systemd=0
if [ "$(cat /proc/1/comm 2>/dev/null)" = systemd ] && command -v systemctl >/dev/null 2>&1; then
  use_systemd=1
fi

# --- packages -----------------------------------------------------------------------------------
missing=()
for pkg in munge slurm-wlm; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed' || missing+=("$pkg")
done
if [ "${#missing[@]}" -gt 0 ]; then
  command -v apt-get >/dev/null 2>&1 || die "no apt-get: install ${missing[*]} (Slurm >= 22.05) by hand"
  export DEBIAN_FRONTEND=noninteractive
  say "installing ${missing[*]} ..."
  # Try the cached package lists first (fast, offline-friendly); update only when that fails.
  if ! apt-get install -o DPkg::Lock::Timeout=300 -y -qq --no-install-recommends "${missing[@]}" >/dev/null 2>&1; then
    say "apt-get install failed with the cached lists; running apt-get update and retrying"
    apt-get update -qq >/dev/null
    apt-get install -o DPkg::Lock::Timeout=300 -y -qq --no-install-recommends "${missing[@]}" >/dev/null \
      || die "apt-get could not install ${missing[*]}"
  fi
fi
for bin in munged munge unmunge slurmctld slurmd sinfo scontrol sbatch; do
  command -v "$bin" >/dev/null 2>&1 || die "'$bin' not found after installing munge and slurm-wlm"
done

# --- small helpers ------------------------------------------------------------------------------
# A pid file whose process still runs the named program.
pid_alive() { # pidfile comm
  local pid
  pid=$(cat "$1" 2>/dev/null) || return 1
  [ -n "$pid" ] && [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$2" ] && alive "$pid"
}
# True when the process runs and is not a zombie: PID 1 here (not an init) reaps daemons' exited
# processes only after a while, and a zombie must not count as a running daemon.
alive() { local st; st=$(awk '{print $3}' "/proc/$1/stat" 2>/dev/null) && [ -n "$st" ] && [ "$st" != Z ]; }
# Pids of running daemons of that name (also ones started without our pid file).
daemon_pids() { local pid; for pid in $(pgrep -x "$1" 2>/dev/null); do alive "$pid" && echo "$pid"; done; true; }
# The pgrep first: with no munged, 'munge -n' retries for 2 s before it fails.
munge_ok() { [ -n "$(daemon_pids munged)" ] && munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }
ctld_ok() { timeout 5 scontrol ping 2>/dev/null | grep -q 'is UP'; }
# The node's state as sinfo prints it (idle, mixed, allocated, down*, drained, unknown, ...; a '*'
# means slurmd does not answer), or nothing.
node_state() { timeout 5 sinfo -h -N -n "$NODE" -o '%T' 2>/dev/null | head -n1 || true; }
node_usable() { case "$(node_state)" in idle|mixed|allocated|completing) return 0 ;; *) return 1 ;; esac; }
show_logs() {
  local f
  for f in "$LOG_DIR/slurmctld.log" "$LOG_DIR/slurmd.log" /var/log/munge/munged.log; do
    [ -s "$f" ] || continue
    echo "----- tail of $f -----" >&2
    tail -n 25 "$f" >&2
  done
}
fail() { say "error: $*"; show_logs; exit 1; }
# Sends TERM to each pid, then KILL to those still alive after 10 s.
stop_pids() {
  local pid
  [ "$#" -gt 0 ] || return 0
  kill -TERM "$@" 2>/dev/null || true
  for _ in $(seq 1 50); do
    for pid in "$@"; do alive "$pid" && break; pid=; done
    [ -z "${pid:-}" ] && return 0
    sleep 0.2
  done
  kill -KILL "$@" 2>/dev/null || true
}
stop_daemon() { # name
  local pids
  mapfile -t pids < <(daemon_pids "$1")
  stop_pids ${pids[@]+"${pids[@]}"}
}

# --- slurm.conf ---------------------------------------------------------------------------------
cpus=$(nproc)
# slurmd finds its node (NodeName=localhost) through NodeHostname, so the packaged systemd unit
# works as well as a slurmd started by hand, whatever the machine is called.
host=$(hostname -s 2>/dev/null || uname -n)
mem_total_mb=$(( $(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 ))
# Leave the OS some memory: 10 % clamped to 256..2048 MB. Slurmd drains a node whose RealMemory is
# above what it finds, and MemTotal is stable (MemAvailable is not) so reruns write the same file.
headroom=$(( mem_total_mb / 10 ))
if (( headroom < 256 )); then headroom=256; fi
if (( headroom > 2048 )); then headroom=2048; fi
real_mem=$(( mem_total_mb - headroom ))
def_mem=$(( real_mem / cpus ))

conf_text() {
cat <<EOF
$MARK
ClusterName=anybipe
# 'localhost' is accepted as the controller name whatever the hostname is, so the file works in
# any container or CI runner.
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
SwitchType=switch/none
MailProg=/bin/true

# No cgroups (containers rarely delegate them): plain process tracking, no task confinement.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none

# CPUs and memory are consumable resources, so --cpus-per-task and --mem are honoured when packing
# jobs. Without DefMemPerCPU a job that does not ask for --mem would get the node's whole memory and
# run alone; with it, such a job gets one CPU's share of the memory (and may use that much).
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
DefMemPerCPU=$def_mem

# No cgroup memory limit without task/cgroup: the accounting sampler (every 1 s) kills a job whose
# processes' RSS goes over --mem. It ends FAILED, Reason=JobLaunchFailure, ExitCode=0:9 (as if it
# got SIGKILL; OUT_OF_MEMORY needs task/cgroup) and its stderr says "Exceeded job memory limit".
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherParams=OverMemoryKill
JobAcctGatherFrequency=task=1

# No slurmdbd: nothing to install; scontrol show job is the source of truth...
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
# ... so keep finished jobs in slurmctld's memory for an hour.
MinJobAge=3600

# Fast turn-around for tests: the main scheduler starts a job at its next 1 s tick after submit (no
# 3 s batch_sched_delay), and at once when a job ends. FIFO (sched/builtin), not backfill: 22.05's
# backfill does not save job state when it starts a job, so after a crash of slurmctld such a job
# comes back PENDING and runs a second time.
SchedulerType=sched/builtin
SchedulerParameters=batch_sched_delay=0
# SIGKILL 5 s (not 30) after the SIGTERM of a cancel or time-out. Time limits are checked every 30 s.
KillWait=5
OverTimeLimit=0
# The defaults, on purpose: shorter timeouts only make a loaded CI machine flap the node DOWN.
MessageTimeout=10
SlurmdTimeout=300
InactiveLimit=0
# A node that was DOWN (e.g. slurmd killed) comes back by itself when slurmd registers again.
ReturnToService=2

StateSaveLocation=$SPOOL/ctld
SlurmdSpoolDir=$SPOOL/d
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=$LOG_DIR/slurmctld.log
SlurmdLogFile=$LOG_DIR/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info

# A node with fewer resources than configured is not drained (nproc may see fewer CPUs than slurmd).
SlurmdParameters=config_overrides
NodeName=$NODE NodeHostname=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$real_mem State=UNKNOWN
# Reject at submit a job the node can never run (e.g. more --cpus-per-task than it has) instead of
# leaving it PENDING (Reason=PartitionConfig) for ever.
EnforcePartLimits=ALL
PartitionName=$PARTITION Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
}
want_conf=$(conf_text)

ours=1
if [ -f "$CONF" ] && ! head -n1 "$CONF" | grep -qxF "$MARK"; then ours=0; fi
conf_same=0
if [ -f "$CONF" ] && [ "$(cat "$CONF")" = "$want_conf" ]; then conf_same=1; fi

up_line() { echo "slurm: one-node cluster up (partition $PARTITION, $cpus cpus, $real_mem MB)"; }

# Fast path: everything already runs with this config.
if [ "$restart" = 0 ] && [ "$conf_same" = 1 ] && munge_ok && ctld_ok \
   && [ -n "$(daemon_pids slurmd)" ] && node_usable; then
  up_line
  exit 0
fi

if [ "$ours" = 0 ] && [ "$restart" = 0 ]; then
  if munge_ok && ctld_ok && node_usable; then
    say "$CONF was not written by this script; using the cluster that answers as it is"
    exit 0
  fi
  die "$CONF was not written by this script and its cluster does not answer; rerun with --restart to replace it"
fi

# A changed config (other CPUs/memory, or an older version of this script) needs fresh daemons:
# node definitions are not re-read by 'scontrol reconfigure' in 22.05.
[ "$conf_same" = 1 ] || { [ -f "$CONF" ] && say "slurm.conf changes: restarting the daemons"; restart=1; }

install -d -m 0755 "$CONF_DIR" "$LOG_DIR" "$SPOOL" "$SPOOL/ctld" "$SPOOL/d"
if [ "$conf_same" = 0 ]; then
  tmp_conf=$(mktemp "$CONF_DIR/.slurm.conf.XXXXXX")
  printf '%s\n' "$want_conf" >"$tmp_conf"
  chmod 0644 "$tmp_conf"
  mv -f "$tmp_conf" "$CONF"
fi

# --- munge --------------------------------------------------------------------------------------
if ! munge_ok; then
  if [ ! -s /etc/munge/munge.key ]; then
    say "creating /etc/munge/munge.key"
    install -d -o munge -g munge -m 0700 /etc/munge
    if command -v mungekey >/dev/null 2>&1; then
      mungekey --create --keyfile=/etc/munge/munge.key --force
    else
      dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
    fi
  fi
  # munged refuses a key readable by others or owned by another user.
  chown munge:munge /etc/munge/munge.key
  chmod 0400 /etc/munge/munge.key
  install -d -o munge -g munge -m 0755 /run/munge
  install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge
  if [ "$use_systemd" = 1 ]; then
    systemctl restart munge
  else
    # A dead munged leaves its socket and pid file; --force lets a new one take them over.
    stop_daemon munged
    runuser -u munge -- /usr/sbin/munged --force 9>&-
  fi
  for _ in $(seq 1 50); do munge_ok && break; sleep 0.1; done
  munge_ok || fail "munged does not answer ('munge -n | unmunge' fails)"
fi

# --- slurmctld and slurmd -----------------------------------------------------------------------
if [ "$restart" = 1 ] && [ -n "$(daemon_pids slurmd)$(daemon_pids slurmctld)" ]; then
  say "stopping slurmd and slurmctld"
  if [ "$use_systemd" = 1 ]; then
    systemctl stop slurmd slurmctld 2>/dev/null || true
  fi
  stop_daemon slurmd
  stop_daemon slurmctld
fi

start_ctld() {
  if [ "$use_systemd" = 1 ]; then systemctl start slurmctld; else /usr/sbin/slurmctld -f "$CONF" 9>&-; fi
}
start_slurmd() {
  if [ "$use_systemd" = 1 ]; then systemctl start slurmd; else /usr/sbin/slurmd -f "$CONF" 9>&-; fi
}

started=0
ctld_started_at=
if ! pid_alive /run/slurmctld.pid slurmctld || ! ctld_ok; then
  # A slurmctld that does not answer (hung, or killed without cleaning up) is replaced.
  stop_daemon slurmctld
  say "starting slurmctld"
  ctld_started_at=$SECONDS
  start_ctld || fail "slurmctld did not start"
  for _ in $(seq 1 $(( WAIT_S * 5 ))); do ctld_ok && break; sleep 0.2; done
  ctld_ok || fail "slurmctld does not answer 'scontrol ping' after ${WAIT_S} s"
  started=1
  # A slurmd that kept running would only re-register at slurmctld's first ping (~4 s); a SIGHUP
  # makes it reconfigure and register now. Until then a recovered node looks usable but is not.
  if pid_alive /run/slurmd.pid slurmd; then kill -HUP "$(cat /run/slurmd.pid)" 2>/dev/null || true; fi
fi

if ! pid_alive /run/slurmd.pid slurmd; then
  stop_daemon slurmd
  say "starting slurmd"
  start_slurmd || fail "slurmd did not start"
  started=1
fi

# Wait for the node to register; resume it if a past failure left it down or drained.
resumed=0
state=
for _ in $(seq 1 $(( WAIT_S * 5 ))); do
  state=$(node_state)
  case "$state" in
    idle|mixed|allocated|completing) break ;;
    down|drain*|fail*)
      # 'down*' (with the star) means slurmd has not answered yet: wait. Without the star slurmd
      # answers but a past reason keeps the node out: resume it, once.
      if [ "$resumed" = 0 ]; then
        say "node $NODE is $state ($(timeout 5 sinfo -h -N -n "$NODE" -o '%E' 2>/dev/null)); resuming it"
        timeout 5 scontrol update nodename="$NODE" state=resume || true
        resumed=1
      fi ;;
  esac
  sleep 0.2
done
node_usable || fail "node $NODE is '${state:-not known}' after ${WAIT_S} s, not idle ($(timeout 5 sinfo -h -N -n "$NODE" -o '%E' 2>/dev/null || true))"

# After a (re)start, run one job end to end on an idle node: it proves munge, slurmctld and slurmd
# work together, and it waits out slurmctld's first ~3 s, in which it starts no job (its
# SchedulerParameters are only read at its first scheduling pass), so tests see steady latencies.
if [ "$started" = 1 ] && [ "$(node_state)" = idle ]; then
  job=$(timeout 10 sbatch --parsable --job-name=setup-slurm-check --output=/dev/null --time=1 \
          --chdir=/ --wrap true 2>&1) || fail "sbatch of a check job failed: $job"
  job_state=
  for _ in $(seq 1 $(( WAIT_S * 5 ))); do
    job_state=$(timeout 5 scontrol show job -o "$job" 2>/dev/null | grep -o 'JobState=[A-Z_]*' || true)
    job_state=${job_state#JobState=}
    case "$job_state" in
      COMPLETED) break ;;
      PENDING|CONFIGURING|RUNNING|COMPLETING|"") sleep 0.2 ;;
      *) break ;;
    esac
  done
  [ "$job_state" = COMPLETED ] || fail "check job $job ended '${job_state:-unknown}', not COMPLETED: $(timeout 5 scontrol show job -o "$job" 2>/dev/null | grep -o 'Reason=[^ ]*' || true)"
elif [ -n "$ctld_started_at" ]; then
  # Jobs run on the node (recovered after a crash): no check job, but still wait out those ~3 s.
  while (( SECONDS - ctld_started_at < 4 )); do sleep 0.2; done
fi
up_line
