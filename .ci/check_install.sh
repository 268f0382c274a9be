#!/usr/bin/env bash
# make check-install: what a user outside a clone gets from `pip install .` with no extras.
#   1. the wheel builds without a deprecation warning (pip -v shows the build backend's output);
#   2. a clean venv installs it (no torch, gpytorch, mujoco, yourdfpy); time and size printed;
#   3. in an empty folder outside the clone: `synpipe demo` (corpus + data/raw/demo/synpipe.yaml)
#      and a PCA-only `synpipe run --raw` on its glove recordings, to the report;
#   4. the demo pipeline itself (`synpipe run`, which finds data/raw/demo/synpipe.yaml) is refused
#      with one error line naming the extra it needs.
# Needs the package index (or a pip cache).  KEEP=1 keeps the folder; PYTHON picks the interpreter.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
tmp=$(mktemp -d "${TMPDIR:-/tmp}/synpipe-check-install.XXXXXX")
[ "${KEEP:-0}" = 1 ] && echo "folder: $tmp" || trap 'rm -rf "$tmp"' EXIT
py=${PYTHON:-python3}

echo "== building the wheel (from a copy of the tracked and new files: no stale build/ of the clone)"
mkdir "$tmp/src"
(cd "$repo" && git ls-files -z --cached --others --exclude-standard \
  | while IFS= read -r -d '' f; do if [ -e "$f" ] || [ -L "$f" ]; then printf '%s\0' "$f"; fi; done \
  | tar --null -cf - -T -) | tar -xf - -C "$tmp/src"
"$py" -m pip wheel -q --no-deps -v -w "$tmp/wheel" "$tmp/src" > "$tmp/build.log" 2>&1 \
  || { cat "$tmp/build.log"; exit 1; }
if grep -i "deprecat" "$tmp/build.log"; then echo "check-install: the build warns (above)"; exit 1; fi

echo "== pip install into a clean venv (no extras)"
t0=$(date +%s)
"$py" -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install -q --upgrade pip
"$tmp/venv/bin/python" -m pip install -q "$tmp"/wheel/synpipe-*.whl
t1=$(date +%s)
echo "installed in $((t1 - t0)) s; the venv is $(du -sm "$tmp/venv" | cut -f1) MB"
"$tmp/venv/bin/python" -c "
import importlib.util
there = [m for m in ('torch', 'gpytorch', 'mujoco', 'yourdfpy', 'xacro') if importlib.util.find_spec(m)]
assert not there, f'installed without extras, yet found {there}'"

echo "== the demo corpus and a PCA-only run --raw, in an empty folder"
mkdir "$tmp/work"
cd "$tmp/work"
syn="$tmp/venv/bin/synpipe"
"$syn" demo --size small --out data/raw/demo
test -f data/raw/demo/synpipe.yaml
t2=$(date +%s)
"$syn" run --raw data/raw/demo/grasps --name gloves
test -f reports/gloves/index.html && test -f reports/gloves/metrics.parquet
echo "run --raw: $(($(date +%s) - t2)) s; report in reports/gloves/"

echo "== the demo pipeline without its extras: one error line"
if "$syn" run --dry-run > out.txt 2> err.txt; then
  echo "check-install: expected the demo config to need an extra"; exit 1
fi
cat err.txt
grep -q "^error: .* needs the [a-z]* extra: pip install 'synpipe\[[a-z]*\]'" err.txt
[ "$(wc -l < err.txt)" = 1 ]
echo "check-install: ok"
