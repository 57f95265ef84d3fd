#!/usr/bin/env bash
# The documentation site: a fresh virtual environment with docs/requirements.txt, then
# `mkdocs build --strict` (every warning an error) into site/. The Python API pages are read
# statically from crates/tdfalcon-py/python (no Rust build). With --rustdoc, the Rust API
# documentation (cargo doc) is copied into site/rustdoc/. Called by .ci/run.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"

python="${PYTHON:-python3}"
venv="$(mktemp -d "${TMPDIR:-/tmp}/tdfalcon-docs.XXXXXX")"
trap 'rm -rf "$venv"' EXIT

echo "== docs: virtual environment in $venv ($("$python" --version))"
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -r docs/requirements.txt

echo "== docs: mkdocs build --strict"
NO_MKDOCS_2_WARNING=1 "$venv/bin/mkdocs" build --strict --site-dir "$root/site"

if [ "${1:-}" = "--rustdoc" ]; then
  echo "== docs: cargo doc (tdfalcon, minefield) into site/rustdoc"
  cargo doc --no-deps -p tdfalcon -p tdfalcon-minefield
  rm -rf "$root/site/rustdoc"
  cp -r "${CARGO_TARGET_DIR:-$root/target}/doc" "$root/site/rustdoc"
fi
echo "== docs: site/index.html"
