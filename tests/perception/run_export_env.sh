#!/usr/bin/env bash
# Build (once) the export environment .venv-export and run the perception tests that need
# ultralytics there: agreement with ultralytics.YOLO(onnx).predict, and model export from
# yolov8n.yaml offline. The daemon's own .venv never gets torch; these tests skip in it.
#
#   bash tests/perception/run_export_env.sh            # from the repository root
#   EXPORT_VENV=/path/to/venv bash tests/perception/run_export_env.sh
#
# Everything comes from the package index (torch from the local wheel mirror); nothing is
# downloaded at run time: YOLO_OFFLINE=1, and Ultralytics' settings go to a temporary dir.
set -euo pipefail
cd "$(dirname "$0")/../.."
VENV="${EXPORT_VENV:-.venv-export}"
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import ultralytics, onnx, onnxruntime, cv2, pytest" 2>/dev/null; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q torch==2.14.1 torchvision==0.29.1 ultralytics onnx onnxruntime \
        pytest pytest-timeout
fi
"$VENV/bin/pip" install -q -e . --no-deps
export YOLO_OFFLINE=1
YOLO_CONFIG_DIR="$(mktemp -d)"
export YOLO_CONFIG_DIR
trap 'rm -rf "$YOLO_CONFIG_DIR"' EXIT
"$VENV/bin/python" -m pytest -q -p no:cacheprovider \
    tests/perception/test_ultralytics_agreement.py tests/perception/test_export.py "$@"
