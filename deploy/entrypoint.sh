#!/bin/sh
# The image's entry point: the first argument chooses the role, the rest goes to it.
set -eu
role="${1:-}"
case "$role" in
  master) shift; exec /usr/local/bin/eant-master "$@" ;;
  worker) shift; exec /usr/local/bin/eant-worker "$@" ;;
  *)
    echo "usage: IMAGE master ARGS... | IMAGE worker ARGS... (got '${role}')" >&2
    echo "  master: eant-master, e.g. master run --listen 0.0.0.0:50051 --workers 0 --continue" >&2
    echo "  worker: eant-worker, e.g. worker --master http://MASTER:50051" >&2
    exit 64
    ;;
esac
