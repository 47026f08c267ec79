#!/usr/bin/env bash
# The RGB sensor's cost on a GPU (issue 25): run on a machine with an NVIDIA GPU and its EGL driver,
# from the repository root with the package installed. Writes $OUT/gpu/env_speed.{json,md} (OUT
# defaults to benchmarks/results). The CPU numbers of the same command: benchmarks/results/perception/.
set -euo pipefail
OUT="${OUT:-benchmarks/results}"
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version --format=csv || echo "no nvidia-smi"
export MUJOCO_GL=egl
python -m benchmarks.env_speed --ids door_gym/Drawer-v2,door_gym/RoomDoorHallway-v2 --steps 500 --resets 50 \
    --uniform-steps 0 --sensor-steps 300 --out "$OUT/gpu"
cat "$OUT/gpu/env_speed.md"
