#!/usr/bin/env bash
# Bring a fresh Debian 12 machine to a state where the workspace builds, tests and runs.
# Idempotent: every step checks first and skips what is already present. Writes nothing outside
# the repository except through apt.
set -euo pipefail
cd "$(dirname "$0")/.."

log() { printf '[setup] %s\n' "$*"; }

# --- Debian packages -----------------------------------------------------------------------
apt_packages=(build-essential pkg-config clang libclang-dev libopencv-dev python3-venv python3-pip)
missing=()
for p in "${apt_packages[@]}"; do
  if ! dpkg -s "$p" >/dev/null 2>&1; then missing+=("$p"); fi
done
if [ ${#missing[@]} -gt 0 ]; then
  log "installing Debian packages: ${missing[*]}"
  sudo_cmd=""
  if [ "$(id -u)" -ne 0 ]; then sudo_cmd="sudo"; fi
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  log "Debian packages present"
fi

# --- Python venv: ONNX Runtime (the C library ort loads), onnx (test models), rerun viewer ----
venv=.venv
py_pins=(onnxruntime==1.31.1 onnx rerun-sdk==0.36.3)
python_bin=${PYTHON:-python3}
if [ ! -x "$venv/bin/python" ]; then
  log "creating $venv"
  "$python_bin" -m venv "$venv"
fi
stamp="$venv/.pins"
want=$(printf '%s\n' "${py_pins[@]}")
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  log "installing Python packages: ${py_pins[*]}"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "${py_pins[@]}"
  printf '%s\n' "$want" >"$stamp"
else
  log "Python packages present"
fi

ort_lib=$(ls "$venv"/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.* 2>/dev/null | head -n 1 || true)
if [ -z "$ort_lib" ]; then
  log "error: ONNX Runtime library not found under $venv after install"
  exit 1
fi
log "ONNX Runtime: $ort_lib"

# --- Rust toolchain sanity ----------------------------------------------------------------
if ! command -v cargo >/dev/null 2>&1; then
  log "error: cargo not found; this project needs Rust 1.95 (rustup) on PATH"
  exit 1
fi
log "ready ($(cargo --version))"
