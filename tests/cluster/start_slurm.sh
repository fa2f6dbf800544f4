#!/usr/bin/env bash
# Start a single-node SLURM cluster on 127.0.0.1 for testing the workflow's SLURM profile:
# munged, MariaDB + slurmdbd (accounting, so sacct works), slurmctld and slurmd.
#
#   tests/cluster/start_slurm.sh [DIR]      DIR: $SLURM_TEST_DIR, else /tmp/facade3d-slurm
#
# Needs root (Debian/Ubuntu: installs the packages when missing). State, spool, pid and log
# files, the database and the PID of every daemon started here (DIR/daemons.pid) live under
# DIR; /etc/slurm/slurm.conf and slurmdbd.conf are written there (the SLURM executor's job
# step clears SLURM_CONF) after backing up what was there; tests/cluster/stop_slurm.sh DIR
# stops exactly those daemons and restores /etc/slurm. Safe to re-run: daemons still
# running are kept. Environment: FACADE3D_SLURM_DB_PORT (MariaDB port, default 13306),
# FACADE3D_SLURM_START_TIMEOUT (seconds to wait for each daemon, default 60).
set -euo pipefail
export PATH=$PATH:/usr/sbin:/sbin

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
DIR=${1:-${SLURM_TEST_DIR:-/tmp/facade3d-slurm}}
DB_PORT=${FACADE3D_SLURM_DB_PORT:-13306}
TIMEOUT=${FACADE3D_SLURM_START_TIMEOUT:-60}
CLUSTER=facade3d
HOST=$(hostname -s)
MARK="# facade3d test cluster:"

say() { echo "start_slurm: $*"; }
die() {
    echo "start_slurm: error: $*" >&2
    exit 1
}

[ "$(id -u)" = 0 ] || die "run as root: it installs packages, writes /etc/slurm and starts daemons as root"
mkdir -p "$DIR"
DIR=$(cd "$DIR" && pwd)
PIDS=$DIR/daemons.pid
mkdir -p "$DIR"/{state,spool,run,log,etc-backup}

# --- packages -------------------------------------------------------------------------
missing=()
for pair in slurmctld:slurmctld slurmd:slurmd sinfo:slurm-client sacctmgr:slurm-client \
    munged:munge mariadbd:mariadb-server mariadb:mariadb-client slurmdbd:slurmdbd; do
    command -v "${pair%%:*}" >/dev/null || missing+=("${pair#*:}")
done
if ((${#missing[@]})); then
    packages=$(printf '%s\n' "${missing[@]}" | sort -u | tr '\n' ' ')
    command -v apt-get >/dev/null || die "missing ${packages}and no apt-get: install them with your package manager"
    say "installing ${packages}(apt-get, log in $DIR/log/apt.log)"
    # Keep the packages' maintainer scripts from starting system daemons of their own.
    policy=/usr/sbin/policy-rc.d
    made_policy=
    if [ ! -e "$policy" ]; then
        printf '#!/bin/sh\nexit 101\n' >"$policy"
        chmod 755 "$policy"
        made_policy=1
    fi
    status=0
    {
        DEBIAN_FRONTEND=noninteractive apt-get update -qq &&
            DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $packages
    } >>"$DIR/log/apt.log" 2>&1 || status=$?
    [ -z "$made_policy" ] || rm -f "$policy"
    [ "$status" = 0 ] || die "apt-get failed (exit $status); see $DIR/log/apt.log"
fi

# --- helpers --------------------------------------------------------------------------
recorded() { # name: the last PID recorded for it
    [ -f "$PIDS" ] && awk -v n="$1" '$1 == n { p = $2 } END { print p }' "$PIDS"
}
alive() { # name pid: that PID is still this daemon (not a reused PID)
    [ -n "$2" ] && [ -r "/proc/$2/comm" ] && [ "$(cat "/proc/$2/comm")" = "$1" ]
}
running() { alive "$1" "$(recorded "$1")"; }
launch() { # name command...: detached, in the foreground mode of the daemon; records its PID
    local name=$1
    shift
    if running "$name"; then
        say "$name already running (pid $(recorded "$name"))"
        return
    fi
    setsid "$@" </dev/null >>"$DIR/log/$name.out" 2>&1 &
    local pid=$!
    echo "$name $pid" >>"$PIDS"
    sleep 0.2
    alive "$name" "$pid" || die "$name exited at once; see $DIR/log/$name.out and $DIR/log/$name.log"
    say "started $name (pid $pid)"
}
wait_until() { # what command...: retry until it succeeds or TIMEOUT passes
    local what=$1
    shift
    local deadline=$((SECONDS + TIMEOUT))
    until "$@" >/dev/null 2>&1; do
        ((SECONDS < deadline)) || die "$what not ready after ${TIMEOUT} s; logs in $DIR/log"
        sleep 0.5
    done
}

# --- /etc/slurm -----------------------------------------------------------------------
for name in slurm.conf slurmdbd.conf; do
    target=/etc/slurm/$name
    if [ -f "$target" ] && head -n 1 "$target" | grep -q "^$MARK"; then
        owner=$(head -n 1 "$target" | sed "s/^$MARK //")
        [ "$owner" = "$DIR" ] || die "$target belongs to the test cluster in $owner; stop it first: $HERE/stop_slurm.sh $owner"
    elif [ ! -e "$DIR/etc-backup/$name" ] && [ ! -e "$DIR/etc-backup/$name.absent" ]; then
        if [ -e "$target" ]; then
            cp -a "$target" "$DIR/etc-backup/$name"
            say "backed up $target to $DIR/etc-backup/$name"
        else
            touch "$DIR/etc-backup/$name.absent"
        fi
    fi
done
[ -f "$DIR/db.pass" ] || (umask 077 && head -c 18 /dev/urandom | base64 | tr -d '/+=' >"$DIR/db.pass")
memory_mb=$(awk '/^MemAvailable:/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)
node=$(slurmd -C | head -n 1 | sed -e "s/^NodeName=[^ ]*/NodeName=$HOST NodeAddr=127.0.0.1/" \
    -e "s/RealMemory=[0-9]*/RealMemory=$memory_mb/")
mkdir -p /etc/slurm
substitute() {
    sed -e "s|@DIR@|$DIR|g" -e "s|@HOST@|$HOST|g" -e "s|@DB_PORT@|$DB_PORT|g" \
        -e "s|@DB_PASS@|$(cat "$DIR/db.pass")|g" -e "s|@NODE@|$node|g" "$1"
}
substitute "$HERE/slurm.conf.in" >/etc/slurm/slurm.conf.new
chmod 644 /etc/slurm/slurm.conf.new
mv /etc/slurm/slurm.conf.new /etc/slurm/slurm.conf
(umask 077 && substitute "$HERE/slurmdbd.conf.in" >/etc/slurm/slurmdbd.conf.new)
mv /etc/slurm/slurmdbd.conf.new /etc/slurm/slurmdbd.conf
say "wrote /etc/slurm/slurm.conf ($node) and /etc/slurm/slurmdbd.conf"

# --- munge (its default socket: slurmctld reaches slurmdbd only through it) -------------
if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    (umask 077 && head -c 1024 /dev/urandom >/etc/munge/munge.key)
    chown munge:munge /etc/munge/munge.key
    say "created /etc/munge/munge.key"
fi
mkdir -p /run/munge
chown munge:munge /run/munge
chmod 755 /run/munge
if running munged; then
    say "munged already running (pid $(recorded munged))"
elif munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1; then
    say "a munged not started here answers on /run/munge/munge.socket.2: using it, leaving it alone"
else
    rm -f /run/munge/munge.socket.2 /run/munge/munge.socket.2.lock
    launch munged setpriv --reuid=munge --regid=munge --init-groups munged --foreground
    wait_until "munged" sh -c 'munge -n </dev/null | unmunge'
fi

# --- MariaDB and the accounting database ------------------------------------------------
if [ ! -d "$DIR/mysql/mysql" ]; then
    say "initialising MariaDB in $DIR/mysql"
    mariadb-install-db --no-defaults --datadir="$DIR/mysql" --user=root \
        --auth-root-authentication-method=socket --skip-test-db >>"$DIR/log/mariadb-install.log" 2>&1 ||
        die "mariadb-install-db failed; see $DIR/log/mariadb-install.log"
fi
launch mariadbd mariadbd --no-defaults --datadir="$DIR/mysql" --socket="$DIR/run/mysqld.sock" \
    --port="$DB_PORT" --bind-address=127.0.0.1 --skip-name-resolve --user=root \
    --pid-file="$DIR/run/mariadbd.pid" --log-error="$DIR/log/mariadbd.log"
sql() { mariadb --no-defaults --socket="$DIR/run/mysqld.sock" -uroot -e "$1"; }
wait_until "MariaDB on 127.0.0.1:$DB_PORT" sql "SELECT 1"
pass=$(cat "$DIR/db.pass")
sql "CREATE DATABASE IF NOT EXISTS slurm_acct_db;
     CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY '$pass';
     ALTER USER 'slurm'@'127.0.0.1' IDENTIFIED BY '$pass';
     GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';"
say "database slurm_acct_db and user slurm@127.0.0.1 ready"

# --- slurmdbd, the cluster in accounting, slurmctld, slurmd ---------------------------------
launch slurmdbd slurmdbd -D
wait_until "slurmdbd" sacctmgr -n list cluster
if ! sacctmgr -n -P list cluster format=cluster | grep -qx "$CLUSTER"; then
    sacctmgr -i add cluster "$CLUSTER" >/dev/null
    say "registered cluster $CLUSTER in accounting"
fi
launch slurmctld slurmctld -D
wait_until "slurmctld" scontrol ping
launch slurmd slurmd -D
deadline=$((SECONDS + TIMEOUT))
until [ "$(sinfo -h -N -n "$HOST" -o %t 2>/dev/null)" = idle ]; do
    if ((SECONDS >= deadline)); then
        scontrol show node "$HOST" >&2 || true
        die "node $HOST not idle after ${TIMEOUT} s (state: $(sinfo -h -N -n "$HOST" -o %t 2>&1)); logs in $DIR/log"
    fi
    sleep 0.5
done
say "cluster $CLUSTER ready: partition debug, node $HOST idle; stop with $HERE/stop_slurm.sh $DIR"
