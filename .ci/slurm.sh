#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for the Slurm executor's test (issue 30):
#
#   .ci/slurm.sh start DIR    # munged (if not running), slurmctld and slurmd, config in DIR
#   .ci/slurm.sh stop DIR     # stops the daemons it started (and munged, if it started it)
#
# Needs Debian's slurm-wlm and munge (`.ci/run` installs them) and root, as CI has. The
# node is this host with all its CPUs, proctrack/linuxproc and task/none (no cgroups), no
# accounting; state, spool and logs live in DIR. `start` prints the SLURM_CONF to export.
set -euo pipefail
cmd=${1:?usage: .ci/slurm.sh start|stop DIR}
dir=$(mkdir -p "${2:?usage: .ci/slurm.sh start|stop DIR}" && cd "$2" && pwd)
conf="$dir/slurm.conf"

stop_pid() { # PIDFILE
    [ -f "$1" ] || return 0
    local pid; pid=$(cat "$1")
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
    rm -f "$1"
}

case "$cmd" in
start)
    mkdir -p "$dir/state" "$dir/spool" "$dir/log"
    # A munged that answers is used as it is (and left running by `stop`).
    if ! munge -n </dev/null >/dev/null 2>&1; then
        mkdir -p /etc/munge /var/lib/munge /var/log/munge /run/munge
        [ -s /etc/munge/munge.key ] || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
        chown -R munge:munge /etc/munge /var/lib/munge /var/log/munge /run/munge
        chmod 0700 /etc/munge && chmod 0400 /etc/munge/munge.key
        su -s /bin/sh munge -c munged 2>/dev/null || munged --force
        # Once its socket is there the daemon has forked; its pid is for `stop`.
        for _ in $(seq 100); do [ -S /run/munge/munge.socket.2 ] && break; sleep 0.1; done
        cat /run/munge/munged.pid > "$dir/munged.pid" 2>/dev/null \
            || pgrep -n -x munged > "$dir/munged.pid"
        touch "$dir/munged.started"
    fi
    host=$(hostname -s)
    cat > "$conf" <<CONF
# Written by .ci/slurm.sh: a one-node cluster for the test of the Slurm executor.
ClusterName=garmnet-ci
SlurmctldHost=$host
SlurmUser=$(id -un)
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SlurmctldPort=6817
SlurmdPort=6818
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF="$conf"
    slurmctld -f "$conf"
    slurmd -f "$conf"
    for _ in $(seq 60); do
        if sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
            echo "export SLURM_CONF=$conf"
            exit 0
        fi
        sleep 1
    done
    echo "error: the one-node cluster did not come up; logs in $dir/log" >&2
    sinfo >&2 || true
    exit 1
    ;;
stop)
    stop_pid "$dir/slurmd.pid"
    stop_pid "$dir/slurmctld.pid"
    if [ -f "$dir/munged.started" ]; then
        stop_pid "$dir/munged.pid"
        rm -f "$dir/munged.started"
    fi
    ;;
*)
    echo "usage: .ci/slurm.sh start|stop DIR" >&2
    exit 2
    ;;
esac
