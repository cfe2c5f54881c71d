#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for tests: munged, slurmctld and slurmd started
# directly (no systemd), as root, with every file under one directory.
#
#   source scripts/slurm/cluster.sh
#   cluster_start DIR     # installs slurm-wlm and munge when missing; exports SLURM_CONF
#   …sbatch, squeue, scancel…
#   cluster_stop          # stops the daemons cluster_start started, by their PIDs
#
# Debian 12's slurm-wlm (22.05). The node is this host (`hostname -s`) at 127.0.0.1 with
# `nproc` CPUs (SLURM_TEST_CPUS overrides: more than the cores oversubscribes them) and 90 % of
# `free -m`'s memory; ports from SLURM_TEST_PORT (default 16817 and the next one), so a real
# cluster's daemons on the default ports are not disturbed.

cluster_dir=""
cluster_pids=()

cluster_install() {
    local missing=()
    command -v munged >/dev/null || missing+=(munge)
    command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v sbatch >/dev/null \
        || missing+=(slurm-wlm)
    if ((${#missing[@]})); then
        echo "cluster: installing ${missing[*]}" >&2
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${missing[@]}" >/dev/null \
            || { apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${missing[@]}" >/dev/null; }
    fi
}

# Waits up to $2 seconds for the command $1 to succeed.
cluster_wait_for() {
    local i
    for ((i = 0; i < $2 * 10; i++)); do
        eval "$1" >/dev/null 2>&1 && return 0
        sleep 0.1
    done
    return 1
}

cluster_start() {
    cluster_dir=$1
    [[ $(id -u) == 0 ]] || { echo "cluster: the test cluster runs as root" >&2; return 1; }
    cluster_install
    local host mem cpus port=${SLURM_TEST_PORT:-16817}
    host=$(hostname -s)
    cpus=${SLURM_TEST_CPUS:-$(nproc)}
    mem=$(( $(free -m | awk '/^Mem:/ {print $2}') * 9 / 10 ))
    mkdir -p "$cluster_dir"/{munge,state,spool,log}
    chmod 700 "$cluster_dir/munge"
    mungekey --create --keyfile="$cluster_dir/munge/munge.key" --force
    chmod 400 "$cluster_dir/munge/munge.key"
    munged --force --socket="$cluster_dir/munge/socket" --key-file="$cluster_dir/munge/munge.key" \
        --pid-file="$cluster_dir/munge/munged.pid" --log-file="$cluster_dir/log/munged.log" \
        --seed-file="$cluster_dir/munge/seed"
    cluster_wait_for "test -s '$cluster_dir/munge/munged.pid'" 10 || { echo "cluster: munged did not start" >&2; return 1; }
    cluster_pids+=("$(cat "$cluster_dir/munge/munged.pid")")
    cat >"$cluster_dir/slurm.conf" <<CONF
ClusterName=weavelight-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$cluster_dir/munge/socket
StateSaveLocation=$cluster_dir/state
SlurmdSpoolDir=$cluster_dir/spool
SlurmctldPidFile=$cluster_dir/slurmctld.pid
SlurmdPidFile=$cluster_dir/slurmd.pid
SlurmctldLogFile=$cluster_dir/log/slurmctld.log
SlurmdLogFile=$cluster_dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
SlurmdParameters=config_overrides
ReturnToService=2
MinJobAge=3600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF=$cluster_dir/slurm.conf
    slurmctld -i -f "$SLURM_CONF"   # -i: ignore any state a previous test left
    cluster_wait_for "test -s '$cluster_dir/slurmctld.pid'" 20 || { echo "cluster: slurmctld did not start" >&2; tail "$cluster_dir/log/slurmctld.log" >&2; return 1; }
    cluster_pids+=("$(cat "$cluster_dir/slurmctld.pid")")
    slurmd -f "$SLURM_CONF"
    cluster_wait_for "test -s '$cluster_dir/slurmd.pid'" 20 || { echo "cluster: slurmd did not start" >&2; tail "$cluster_dir/log/slurmd.log" >&2; return 1; }
    cluster_pids+=("$(cat "$cluster_dir/slurmd.pid")")
    cluster_wait_for "sinfo -h -N -o %T | grep -qx idle" 30 \
        || { echo "cluster: node $host never became idle:" >&2; sinfo -N >&2; tail "$cluster_dir/log/slurmd.log" >&2; return 1; }
    echo "cluster: $host up (CPUs=$cpus, RealMemory=$mem MB; SLURM_CONF=$SLURM_CONF)" >&2
}

cluster_stop() {
    local pid i
    # Newest first: slurmd, slurmctld, munged.
    for ((i = ${#cluster_pids[@]} - 1; i >= 0; i--)); do
        pid=${cluster_pids[i]}
        kill "$pid" 2>/dev/null || continue
        cluster_wait_for "! kill -0 $pid" 10 || kill -9 "$pid" 2>/dev/null || true
    done
    cluster_pids=()
}
