#!/usr/bin/env bash
# Stop the test cluster that tests/cluster/start_slurm.sh started in DIR and restore /etc/slurm.
#
#   tests/cluster/stop_slurm.sh [DIR]      DIR: $SLURM_TEST_DIR, else /tmp/facade3d-slurm
#
# Stops exactly the daemons recorded in DIR/daemons.pid (SIGTERM, then SIGKILL after 15 s),
# never by name; puts back the slurm.conf/slurmdbd.conf it backed up (or removes its own).
# Leaves DIR (logs, database) in place. Safe to re-run.
set -euo pipefail
export PATH=$PATH:/usr/sbin:/sbin

DIR=${1:-${SLURM_TEST_DIR:-/tmp/facade3d-slurm}}
MARK="# facade3d test cluster:"

say() { echo "stop_slurm: $*"; }

[ "$(id -u)" = 0 ] || {
    echo "stop_slurm: error: run as root" >&2
    exit 1
}
if [ ! -d "$DIR" ]; then
    say "no test cluster directory $DIR: nothing to stop"
    exit 0
fi
DIR=$(cd "$DIR" && pwd)
PIDS=$DIR/daemons.pid

alive() { # name pid: that PID is still this daemon (not a reused PID)
    [ -r "/proc/$2/comm" ] && [ "$(cat "/proc/$2/comm")" = "$1" ]
}
wait_gone() { # name pid tenths: wait up to tenths x 0.1 s for it to exit
    for _ in $(seq "$3"); do
        alive "$1" "$2" || return 0
        sleep 0.1
    done
}
ours() { # file: written by start_slurm.sh for this DIR
    [ -f "$1" ] && [ "$(head -n 1 "$1")" = "$MARK $DIR" ]
}

if [ -f "$PIDS" ]; then
    # Jobs still on the cluster would leave their slurmstepd behind.
    ctld=$(awk '$1 == "slurmctld" { p = $2 } END { print p }' "$PIDS")
    if ours /etc/slurm/slurm.conf && [ -n "$ctld" ] && alive slurmctld "$ctld"; then
        jobs=$(squeue -h -o %A 2>/dev/null || true)
        if [ -n "$jobs" ]; then
            say "cancelling jobs $(echo $jobs)"
            scancel $jobs || true
            sleep 2
        fi
    fi
    for name in slurmd slurmctld slurmdbd mariadbd munged; do
        for pid in $(awk -v n="$name" '$1 == n { print $2 }' "$PIDS"); do
            if ! alive "$name" "$pid"; then
                say "$name (pid $pid) is not running"
                continue
            fi
            say "stopping $name (pid $pid)"
            kill -TERM "$pid" 2>/dev/null || true
            wait_gone "$name" "$pid" 150
            if alive "$name" "$pid"; then
                say "$name (pid $pid) ignored SIGTERM for 15 s: SIGKILL"
                kill -KILL "$pid" 2>/dev/null || true
                wait_gone "$name" "$pid" 50
                ! alive "$name" "$pid" || say "warning: $name (pid $pid) still running"
            fi
        done
    done
    mv "$PIDS" "$PIDS.stopped"
else
    say "no daemons recorded in $PIDS"
fi

for name in slurm.conf slurmdbd.conf; do
    target=/etc/slurm/$name
    if ! ours "$target"; then
        [ ! -e "$DIR/etc-backup/$name" ] || say "$target is not this cluster's: left alone, its backup stays in $DIR/etc-backup"
        continue
    fi
    if [ -e "$DIR/etc-backup/$name" ]; then
        mv "$DIR/etc-backup/$name" "$target"
        say "restored $target"
    else
        rm -f "$target" "$DIR/etc-backup/$name.absent"
        say "removed $target (there was none before)"
    fi
done
