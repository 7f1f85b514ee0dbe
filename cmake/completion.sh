#!/bin/sh
# Writes the bash completion (OUT) by running the built reachcast-nn (EXE): `completion bash`,
# whole or not at all (a failed run leaves no file for the build to take as done).
exe="$1" out="$2"
"$exe" completion bash > "$out.partial" && mv "$out.partial" "$out" || {
  status=$?
  rm -f "$out.partial"
  exit "$status"
}
