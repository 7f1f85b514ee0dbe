#!/bin/sh
# Writes the bash completion (OUT) by running the built reachcast-nn (EXE): `completion bash`.
# One retry: the build saw this command end once in a general protection fault inside libc's
# memset (kernel log) and could not make it happen again in 360 runs, idle or beside two busy
# loops; until that is found, a second run keeps one rare crash from failing the build, and
# says so.
exe="$1" out="$2"
"$exe" completion bash > "$out.partial" || {
  echo "completion: '$exe completion bash' ended with status $?; running it once more" >&2
  "$exe" completion bash > "$out.partial"
} && mv "$out.partial" "$out" || { status=$?; rm -f "$out.partial"; exit "$status"; }
