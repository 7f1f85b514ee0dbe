#!/usr/bin/env bash
# The house style, checked (the test Style.ClangFormat runs this): every C++ file of the project
# as clang-format formats it under .clang-format, and every .cpp opening with a comment that says
# what it holds. Fix the format with: scripts/check-style.sh --fix
set -euo pipefail
cd "$(dirname "$0")/.."
command -v clang-format >/dev/null || { echo "check-style: clang-format missing (scripts/install-deps.sh installs it)" >&2; exit 1; }
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t files < <(git ls-files -co --exclude-standard -- '*.cpp' '*.h' | grep -v -e '^third_party/' -e '/node_modules/' -e '^build')
else
  mapfile -t files < <(find src tests bench python tools -name '*.cpp' -o -name '*.h' 2>/dev/null | grep -v -e '/node_modules/')
fi
status=0
if [ "${1:-}" = "--fix" ]; then
  clang-format -i "${files[@]}"
else
  clang-format --dry-run --Werror "${files[@]}" || { echo "check-style: files differ from .clang-format (scripts/check-style.sh --fix)" >&2; status=1; }
fi
for f in "${files[@]}"; do
  case "$f" in *.cpp) head -1 "$f" | grep -q '^//' || { echo "check-style: $f: no comment at the top saying what the file holds" >&2; status=1; } ;; esac
done
[ $status -eq 0 ] && echo "check-style: ${#files[@]} files follow .clang-format"
exit $status
