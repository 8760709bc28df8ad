#!/usr/bin/env bash
# One prepared GPU run for issue 12 (segmentation that holds up on streets it has never seen), for
# a session that is lent a GPU machine (device tool). With sequence 0006R0 held out, it trains the
# shipped width (8,32,64), the paper's width (16,64,128, a teacher or a wider model) and the
# shipped width distilled from that teacher (train-seg --teacher), each checkpointed under $OUT
# (a timeout still leaves last.pt), then scores the last epochs on the held-out sequence
# (benchmarks/seg_generalisation.py, ONNX Runtime).
#
#   scripts/train_seg_gpu.sh [CAMVID_DIR] [EPOCHS]        # EPOCHS defaults to 100
#
# The device image has torch, onnx, onnxruntime, typer, rich, pillow, scipy and pyyaml, but no
# pydantic and no network, and the working tree that travels is limited to 64 MiB (the tracked
# files are ~37 MB, CamVid 37 MB). Prepare here, before the one call:
#   echo /.whl/ >> .git/info/exclude; echo /.camvid/ >> .git/info/exclude
#   python3 -m pip download --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
#     --platform manylinux_2_17_x86_64 -d .whl pydantic pydantic-core annotated-types typing-inspection
#   # CamVid recompressed to fit (JPEG quality 85; labels copied as they are; score here on the
#   # originals afterwards with benchmarks/seg_generalisation.py):
#   .venv/bin/python -c "from pathlib import Path; from PIL import Image; import shutil
#   for p in Path('../shared/data/camvid').rglob('*.*'):
#       q = Path('.camvid') / p.relative_to('../shared/data/camvid'); q.parent.mkdir(parents=True, exist_ok=True)
#       Image.open(p).save(q, quality=85) if p.suffix == '.jpg' else shutil.copy(p, q)"
# and run with carry [".whl", ".camvid"] and the command
#   OUT=$OUT/runs scripts/train_seg_gpu.sh .camvid 100
# (bring back $OUT/runs/*/last.pt and train_log.jsonl). Not yet timed on a GPU. If the runs
# outlast one call, copy the returned runs folder to runs/gpu here and call again with carry
# [".whl", ".camvid", "runs/gpu"] and
#   mkdir -p $OUT/runs && cp -r runs/gpu/. $OUT/runs/ && OUT=$OUT/runs scripts/train_seg_gpu.sh .camvid 100
# (each run resumes from its last.pt; finished ones pass at once).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-}
for candidate in "$DATA" .camvid shared/data/camvid ../shared/data/camvid; do
  if [ -n "$candidate" ] && [ -d "$candidate/train" ]; then DATA=$candidate; break; fi
done
[ -d "$DATA/train" ] || { echo "CamVid folder not found (give it as the first argument)" >&2; exit 2; }
EPOCHS=${2:-100}
OUT=${OUT:-runs}
DEVICE=${DEVICE:-cuda}
PY=${PY:-python3}  # the device image's python holds torch
if ! "$PY" -c "import torch" 2>/dev/null; then  # not the device image: a venv of our own
  python3 -m venv .venv-gpu
  .venv-gpu/bin/pip install -q numpy pydantic pyyaml typer rich pillow scipy onnx onnxscript onnxruntime torch
  PY=.venv-gpu/bin/python
fi
export PYTHONPATH=python
if ! "$PY" -c "import pydantic" 2>/dev/null; then
  ls .whl/*.whl > /dev/null 2>&1 || { echo "pydantic missing: carry its wheels in .whl (see above)" >&2; exit 2; }
  "$PY" -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl/*.whl
  export PYTHONPATH=/tmp/site:python
fi
"$PY" -c "import torch; print('torch', torch.__version__, 'cuda', torch.cuda.is_available())"
COMMON=(--data "$DATA" --epochs "$EPOCHS" --batch-size 16 --learning-rate 1e-3 --crop-height 288
  --crop-width 384 --scale 1.0 --workers 8 --device "$DEVICE" --hold-out 0006R0)
# The student distilled from the teacher comes last: it needs the teacher's final checkpoint.
for run in "student 8,32,64" "teacher 16,64,128" "distilled 8,32,64 --teacher $OUT/seq-teacher/last.pt"; do
  read -r name channels extra <<< "$run"
  mkdir -p "$OUT/seq-$name"
  # Held-out mIoU per epoch is in train_log.jsonl (val_miou); resumes from last.pt if present.
  # shellcheck disable=SC2086  # $extra is options, split on purpose
  "$PY" -m semnav.cli train-seg "${COMMON[@]}" --channels "$channels" $extra \
    --out "$OUT/seq-$name" 2>&1 | tail -n 3
  tail -n 1 "$OUT/seq-$name/train_log.jsonl"
  # The device returns at most 8 files: keep last.pt and the log of each run (best.pt is chosen on
  # the held-out sequence and not used; the class weights are recomputed on resume).
  rm -f "$OUT/seq-$name/best.pt" "$OUT/seq-$name/class_weights.json"
done
"$PY" benchmarks/seg_generalisation.py --data "$DATA" --out "$OUT/seg_generalisation_gpu.md" \
  --run "student, GPU=$OUT/seq-student" --run "teacher (paper width), GPU=$OUT/seq-teacher" \
  --run "student distilled from the teacher, GPU=$OUT/seq-distilled"
