#!/usr/bin/env bash
# The whole detector chain: generate twin scenes → R2O + YOLO labels → train → export → evaluate.
# `make train` runs it; every stage skips work already done, so re-running resumes.
#   TRAIN_SCENES (3000) VAL_SCENES (400) TEST_SCENES (400) WORK (train/work) TRAIN_MINUTES (60)
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${WORK:-train/work}
TRAIN_SCENES=${TRAIN_SCENES:-3000}
VAL_SCENES=${VAL_SCENES:-400}
TEST_SCENES=${TEST_SCENES:-400}
TRAIN_MINUTES=${TRAIN_MINUTES:-60}
CHUNK=500
mkdir -p "$WORK"

cargo build -q -p pillow-sim -p vision-host
SIM=target/debug/pillow-sim
VH=target/debug/vision-host

# split name, first seed, scene count, extra pillow-sim flags
make_split() {
  local split=$1 first=$2 count=$3; shift 3
  local done_flag="$WORK/yolo/$split/.done-$count"
  [[ -e $done_flag ]] && { echo "[$split] already converted"; return; }
  local s=0
  while (( s < count )); do
    local n=$(( count - s < CHUNK ? count - s : CHUNK ))
    if [[ -e $WORK/yolo/$split/images/$(printf %08d $(( first + s + n - 1 ))).png ]]; then
      s=$(( s + n ))
      continue  # this chunk was converted by an earlier run
    fi
    echo "[$split] scenes $s..$((s + n)) of $count"
    rm -rf "$WORK/raw"
    "$SIM" dataset --out "$WORK/raw" --scenes "$n" --seed $(( first + s )) "$@"
    "$VH" yolo-dataset --dataset "$WORK/raw" --out "$WORK/yolo/$split"
    s=$(( s + n ))
  done
  rm -rf "$WORK/raw"
  touch "$done_flag"
}

# Training and validation scenes vary everything, the camera included (the paper captured from
# places around the bed); the test split uses seeds never used for training.
VARIED=(--varied --clutter-max --viewpoint-jitter 0.05)
make_split train 0 "$TRAIN_SCENES" "${VARIED[@]}"
make_split val 100000 "$VAL_SCENES" "${VARIED[@]}"
[[ ${1:-} == data ]] && exit 0

PY=train/.venv/bin/python
if [[ ! -x $PY ]]; then
  python3 -m venv train/.venv
fi
"$PY" -m pip install -q -r train/requirements.txt

"$PY" train/train.py --data "$WORK/yolo" --out "$WORK/run" --minutes "$TRAIN_MINUTES" --resume
"$PY" train/export.py --checkpoint "$WORK/run/best.pt" --out models/pillow-yolov4-tiny.onnx

# the held-out test set: the fixed robot camera of `pillow-sim serve` (mount error seed 1, so a
# calibration of the served twin applies), the arm parked as the placement loop captures, full
# clutter, seeds from their own range
TEST="$WORK/test"
if [[ ! -e $TEST/.done-$TEST_SCENES ]]; then
  rm -rf "$TEST"
  "$SIM" dataset --out "$TEST" --scenes "$TEST_SCENES" --seed 1000000 --varied --clutter-max \
    --camera-error-seed 1 --arm-parked
  touch "$TEST/.done-$TEST_SCENES"
fi

# calibrate that camera the way a site does: the twin and the edge controller as processes,
# `vision-host calibrate` over Zenoh
cargo build -q -p edge-controller
CAL="$WORK/calibration.toml"
if [[ ! -e $CAL ]]; then
  "$SIM" serve --robot train-cal --tcp-port 41091 --modbus-port 5591 --camera-error-seed 1 \
    --listen tcp/127.0.0.1:7591 > "$WORK/cal-sim.log" 2>&1 &
  SIM_PID=$!
  sleep 2
  target/debug/edge-controller --edge-config deploy/edge.toml --robot-id train-cal --tcp-port 41091 \
    --modbus-port 5591 --listen tcp/127.0.0.1:7592 --connect tcp/127.0.0.1:7591 > "$WORK/cal-edge.log" 2>&1 &
  EDGE_PID=$!
  "$VH" calibrate --robot train-cal --connect tcp/127.0.0.1:7591 --out "$CAL" || true
  kill "$EDGE_PID" "$SIM_PID" 2>/dev/null || true
  [[ -e $CAL ]] || { echo "calibration failed: see $WORK/cal-*.log"; exit 1; }
fi
for m in paper default; do
  "$VH" eval --dataset "$TEST" --calibration "$CAL" --orientation "$m" --json "$WORK/eval-$m.json"
done
