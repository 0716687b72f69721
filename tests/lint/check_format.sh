#!/usr/bin/env bash
# Every tracked C source and header is formatted as .clang-format says.
# usage: check_format.sh CLANG_FORMAT SOURCE_DIR
# The files are git's tracked *.c/*.h; outside a git checkout (a source
# tarball), every *.c/*.h under the tree except build directories and
# node_modules.
set -euo pipefail
clang_format=$1
src=$2
cd "$src"
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    mapfile -t files < <(git ls-files -- '*.c' '*.h')
else
    mapfile -t files < <(find . \( -name 'build*' -o -name node_modules -o -name .git \) -prune \
                             -o \( -name '*.c' -o -name '*.h' \) -type f -print | sort)
fi
if [ ${#files[@]} -eq 0 ]; then
    echo "no C files found under $src" >&2
    exit 1
fi
# Files another change deleted but git still lists are skipped, not failed.
present=()
for f in "${files[@]}"; do [ -f "$f" ] && present+=("$f"); done
if "$clang_format" --dry-run -Werror "${present[@]}"; then
    echo "${#present[@]} files formatted ($("$clang_format" --version | head -n 1))"
else
    echo "run: clang-format -i on the files above (style: .clang-format)" >&2
    exit 1
fi
