#!/usr/bin/env bash
# The Python package's CI: a fresh virtual environment, the package built and installed with
# pip (maturin, in release mode), then its tests. Run from anywhere; needs only Rust (cargo)
# and Python >= 3.10 with venv and pip. Called by the repository's .ci/run.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
cd "$root"

python="${PYTHON:-python3}"
venv="$(mktemp -d "${TMPDIR:-/tmp}/tdfalcon-py-ci.XXXXXX")"
trap 'rm -rf "$venv"' EXIT

echo "== tdfalcon-py: virtual environment in $venv ($("$python" --version))"
"$python" -m venv "$venv"
export PATH="$venv/bin:$PATH"   # maturin, for the build without isolation below
"$venv/bin/python" -m pip install --quiet --upgrade pip
# tqdm: the training driver's progress bar; pandas: the history test; hypothesis: the property
# tests (tests/test_properties.py, 200 examples each; TDFALCON_HYPOTHESIS_PROFILE=thorough for
# 10 000); Ray (the [ray] extra,
# below): the sweep tests, in local mode and on a loopback cluster (tests/test_sweep.py). Never torch (the
# comparison with Stable-Baselines3 has its own requirements, scripts/requirements-compare.txt).
"$venv/bin/python" -m pip install --quiet "maturin>=1,<2" gymnasium numpy pytest tqdm pandas hypothesis

echo "== tdfalcon-py: the tdfalcon command (the sweep tests compare with it)"
cargo build --quiet --release -p tdfalcon-cli --bin tdfalcon --target-dir "$root/target"
export TDFALCON_BIN="$root/target/release/tdfalcon"

echo "== tdfalcon-py: the abi3 wheel and the sdist (maturin)"
# Keep the Rust build out of the source tree, and reuse it between runs when CARGO_TARGET_DIR
# is set by the caller.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target/tdfalcon-py}"
dist="$venv/dist"
maturin build --quiet --release --manifest-path "$here/Cargo.toml" --out "$dist"
maturin sdist --manifest-path "$here/Cargo.toml" --out "$dist"
wheel=$(ls "$dist"/tdfalcon-*-abi3-*.whl)
sdist=$(ls "$dist"/tdfalcon-*.tar.gz)
# The sdist must build anywhere: its crates and the rule files they include are in it.
# (grep reads the whole list: with -q it would stop early and tar would fail on the pipe.)
tar -tzf "$sdist" | grep '/rules/p1.rules$' > /dev/null
echo "   $(basename "$wheel"), $(basename "$sdist")"

echo "== tdfalcon-py: the wheel in a fresh virtual environment, no Rust toolchain on the PATH"
smoke="$venv/smoke"
"$python" -m venv "$smoke"
"$smoke/bin/python" -m pip install --quiet "$wheel"
no_rust_path="$smoke/bin"
IFS=: read -r -a dirs <<< "$PATH"
for d in "${dirs[@]}"; do
    [[ -x "$d/cargo" || -x "$d/rustc" || "$d" == "$venv/bin" ]] || no_rust_path="$no_rust_path:$d"
done
(cd "$venv" && env PATH="$no_rust_path" "$smoke/bin/python" "$here/smoke.py")

echo "== tdfalcon-py: the wheel with the [ray] extra, for the tests"
"$venv/bin/python" -m pip install --quiet "$wheel[ray]"

echo "== tdfalcon-py: pytest"
cd "$here"
"$venv/bin/python" -m pytest -q -p no:cacheprovider tests
