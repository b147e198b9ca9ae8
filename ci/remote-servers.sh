#!/usr/bin/env bash
# Real servers for the remote-cache tests (tests/cli/remote_*.rs), on 127.0.0.1 only.
#
#   ci/remote-servers.sh install            install nginx (Debian's nginx-light, with WebDAV)
#                                           and moto's S3 server (PyPI `moto[server]`); idempotent
#   ci/remote-servers.sh webdav DIR PORT [read-only]
#                                           nginx serving DIR/data with WebDAV PUT (or without
#                                           it: uploads answered 405) in the foreground
#   ci/remote-servers.sh s3 DIR PORT        moto's S3-compatible server in the foreground
#
# A server runs under `timeout` (PIPELINE_SERVER_TTL seconds, default 1800), so it stops by
# itself even if whoever started it dies; SIGTERM to this process stops it at once.
# Exit 3: the server is not installed (the tests, run with --ignored, then fail under CI=true
# saying so, and elsewhere note it and return; testsupport/src/servers.rs).
set -euo pipefail

ttl="${PIPELINE_SERVER_TTL:-1800}"

install() {
  if ! command -v nginx >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    if ! apt-get install -y --no-install-recommends nginx-light >/dev/null; then
      apt-get update >/dev/null && apt-get install -y --no-install-recommends nginx-light >/dev/null
    fi
    # The package starts a system-wide nginx where it can; the tests start their own.
    if command -v service >/dev/null 2>&1; then service nginx stop >/dev/null 2>&1 || true; fi
  fi
  nginx -v
  if ! python3 -c 'import moto.server, flask, flask_cors' >/dev/null 2>&1; then
    python3 -m pip install --quiet --disable-pip-version-check 'moto[server]'
  fi
  python3 -c 'import importlib.metadata as m; print("moto", m.version("moto"))'
}

webdav() {
  local dir="$1" port="$2" mode="${3:-}"
  command -v nginx >/dev/null 2>&1 || { echo "nginx is not installed (ci/remote-servers.sh install)" >&2; exit 3; }
  mkdir -p "$dir/data" "$dir/tmp"
  dir="$(cd "$dir" && pwd)"
  local methods="dav_methods PUT DELETE; create_full_put_path on; dav_access user:rw group:r all:r;"
  [[ "$mode" == "read-only" ]] && methods=""
  # One process (no master/worker split): it runs as whoever starts it, so the data and
  # body-temp directories are writable by it, and SIGTERM stops everything.
  cat >"$dir/nginx.conf" <<CONF
daemon off;
master_process off;
worker_processes 1;
pid $dir/nginx.pid;
error_log $dir/error.log warn;
events { worker_connections 512; }
http {
  access_log off;
  client_body_temp_path $dir/tmp/body;
  proxy_temp_path $dir/tmp/proxy;
  fastcgi_temp_path $dir/tmp/fastcgi;
  uwsgi_temp_path $dir/tmp/uwsgi;
  scgi_temp_path $dir/tmp/scgi;
  client_max_body_size 0;
  keepalive_requests 100000;
  server {
    listen 127.0.0.1:$port;
    root $dir/data;
    location / {
      log_not_found off;
      $methods
    }
  }
}
CONF
  exec timeout --kill-after=5 "$ttl" nginx -p "$dir" -c "$dir/nginx.conf" -e "$dir/error.log"
}

s3() {
  local dir="$1" port="$2"
  python3 -c 'import moto.server' >/dev/null 2>&1 || { echo "moto[server] is not installed (ci/remote-servers.sh install)" >&2; exit 3; }
  mkdir -p "$dir"
  exec timeout --kill-after=5 "$ttl" python3 -m moto.server -H 127.0.0.1 -p "$port"
}

case "${1:-}" in
  install) install ;;
  webdav) shift; webdav "$@" ;;
  s3) shift; s3 "$@" ;;
  *) echo "usage: $0 install | webdav DIR PORT [read-only] | s3 DIR PORT" >&2; exit 2 ;;
esac
