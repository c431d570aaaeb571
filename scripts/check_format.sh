#!/usr/bin/env bash
# Every C++ file is formatted by .clang-format (a CI check): lists the files clang-format
# would change and exits 1 if there is one. Fix with:
#   clang-format -i $(git ls-files '*.cc' '*.h')
set -euo pipefail
cd "$(dirname "$0")/.."
command -v clang-format > /dev/null || { echo "check_format: clang-format is not installed (scripts/install-deps.sh)"; exit 1; }
bad=0
for f in $(git ls-files '*.cc' '*.h'); do
  if ! clang-format --dry-run -Werror "$f" > /dev/null 2>&1; then
    echo "check_format: $f is not formatted"
    bad=$((bad + 1))
  fi
done
echo "check_format: $bad of $(git ls-files '*.cc' '*.h' | wc -l) files not formatted ($(clang-format --version))"
[ "$bad" -eq 0 ]
