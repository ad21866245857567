#!/usr/bin/env bash
# pg_cluster.sh - a throwaway PostgreSQL server for tests, on a Unix socket in
# a temporary directory (no TCP), started and stopped by the test itself.
#
#   pg_cluster.sh start DIR   initdb + pg_ctl start in DIR (created, must be
#                             empty or absent); prints the libpq conninfo
#                             "host=DIR port=5432 user=postgres dbname=postgres"
#                             on stdout, or "SKIP: cause" and exit 3 when the
#                             server binaries are absent or cannot run.
#   pg_cluster.sh stop DIR    stops the server and removes DIR.
#
# initdb refuses to run as root: as root the cluster belongs to the postgres
# user (runuser); otherwise to the caller. fsync is off: test data only.
# PG_BINDIR=DIR names the server binaries' directory (PG_BINDIR=/none shows
# the skip path).
set -u
cmd=${1:-} dir=${2:-}
[ -n "$cmd" ] && [ -n "$dir" ] || { echo "usage: pg_cluster.sh start|stop DIR" >&2; exit 2; }
# PG_BINDIR: the server binaries' directory (default: the newest Debian one)
bin=
for d in ${PG_BINDIR:-/usr/lib/postgresql/*/bin}; do
	[ -x "$d/initdb" ] && [ -x "$d/pg_ctl" ] && bin=$d
done
as() {
	if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}
case $cmd in
start)
	[ -n "$bin" ] || { echo "SKIP: PostgreSQL server binaries (initdb, pg_ctl) not installed: apt-get install postgresql"; exit 3; }
	if [ "$(id -u)" = 0 ] && ! id postgres >/dev/null 2>&1; then
		echo "SKIP: running as root and there is no postgres user for initdb"; exit 3
	fi
	mkdir -p "$dir" || exit 1
	[ "$(id -u)" = 0 ] && chown postgres "$dir"
	if ! as "$bin/initdb" -D "$dir/data" -A trust -U postgres --no-sync > "$dir/initdb.log" 2>&1; then
		echo "SKIP: initdb failed: $(tail -3 "$dir/initdb.log" | tr '\n' ' ')"; exit 3
	fi
	if ! as "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 \
		-o "-k $dir -c listen_addresses='' -c fsync=off -c full_page_writes=off" start > /dev/null 2>&1; then
		echo "SKIP: the server did not start: $(tail -3 "$dir/server.log" | tr '\n' ' ')"; exit 3
	fi
	echo "host=$dir port=5432 user=postgres dbname=postgres"
	;;
stop)
	[ -n "$bin" ] && [ -d "$dir/data" ] && as "$bin/pg_ctl" -D "$dir/data" -m immediate -w stop > /dev/null 2>&1
	rm -rf "$dir"
	;;
*)
	echo "pg_cluster.sh: unknown command $cmd" >&2; exit 2 ;;
esac
