#!/usr/bin/env bash
# One prepared GPU training run of the segmentation network on CamVid at full resolution,
# for a session that is lent a GPU machine (device tool): sets up a venv with the CUDA build of
# torch, trains with checkpoints under $OUT (so a timeout still leaves the best model), then
# exports and evaluates. Usage: scripts/train_seg_gpu.sh [CAMVID_DIR] [EPOCHS]
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-}
for candidate in "$DATA" shared/data/camvid ../shared/data/camvid; do
  if [ -n "$candidate" ] && [ -d "$candidate/train" ]; then DATA=$candidate; break; fi
done
[ -d "$DATA/train" ] || { echo "CamVid folder not found" >&2; exit 2; }
EPOCHS=${2:-200}
OUT=${OUT:-runs}
python3 -m venv .venv-gpu
.venv-gpu/bin/pip install -q numpy pydantic pyyaml typer rich pillow scipy onnx onnxscript onnxruntime torch
export PYTHONPATH=python
mkdir -p "$OUT/camvid-gpu"
.venv-gpu/bin/python -c "import torch; print('cuda', torch.cuda.is_available(), torch.__version__)"
.venv-gpu/bin/python -m semnav.cli train-seg --data "$DATA" --out "$OUT/camvid-gpu" --epochs "$EPOCHS" \
  --batch-size 16 --crop-height 360 --crop-width 480 --scale 1.0 --workers 8 --device cuda 2>&1 \
  | tail -n 5
tail -n 3 "$OUT/camvid-gpu/train_log.jsonl"
