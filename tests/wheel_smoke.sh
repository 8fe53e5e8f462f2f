#!/usr/bin/env bash
# The built wheel, installed into a fresh venv outside the source tree, used as a user would:
# proves that every file the package needs at run time (trial manifest, stubs, C header, ...) is inside it.
# Usage: wheel_smoke.sh DIST_DIR LOCK_FILE   (needs BROADBENCH_DATA or fetched data)
set -euo pipefail
dist=$(cd "$1" && pwd)
lock="$(cd "$(dirname "$2")" && pwd)/$(basename "$2")"
src=$(cd "$(dirname "$0")/.." && pwd)

# The sdist must hold every tracked file the build reads (and nothing else but PKG-INFO), so that a
# user's `pip install broadbench.tar.gz` compiles what CI tested.
sdist=$(ls "$dist"/broadbench-*.tar.gz)
expected=$(git -C "$src" ls-files Cargo.toml Cargo.lock pyproject.toml README.md crates python | sort)
packed=$(tar tzf "$sdist" | sed 's,^[^/]*/,,' | grep -v -e '^PKG-INFO$' -e '/$' -e '^$' | sort)
if [ "$expected" != "$packed" ]; then
    echo "the sdist $sdist differs from the tracked sources (< tracked only, > sdist only):" >&2
    diff <(echo "$expected") <(echo "$packed") >&2 || true
    exit 1
fi
echo "sdist holds the $(echo "$packed" | wc -l) tracked source files"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -m venv "$work/venv"
"$work/venv/bin/pip" install -q --require-hashes --no-deps -r "$lock"
"$work/venv/bin/pip" install -q --no-deps "$dist"/broadbench-*.whl
cd "$work"
unset PYTHONPATH
bb="$work/venv/bin/broadbench"
run() { echo "+ broadbench $*"; "$bb" "$@"; }
run --version
"$work/venv/bin/python" -m broadbench --version
"$work/venv/bin/python" - <<'PY'
from importlib.resources import files
from pathlib import Path

import broadbench

root = files("broadbench")
assert "site-packages" in str(root), f"broadbench imported from {root}, not from the installed wheel"
for name in ("_core.pyi", "py.typed", "data/manifest.tsv", "algorithms/broadbench_plugin.h"):
    assert root.joinpath(name).is_file(), f"{name} is missing from the wheel"
print("packaged files present:", broadbench.__version__)
PY
run data list > /dev/null
run data verify > /dev/null
run eval madgwick --trials 24
run search madgwick --trials 24 --bootstrap 50 > /dev/null
run report -o report > /dev/null
test -s report/report.html
echo "wheel smoke test passed"
