#!/usr/bin/env bash
# Install what flockd's build and tests need on Debian/Ubuntu:
# - the system libraries libusb-1.0 (Crazyradio, via rusb) and libudev (serialport), with apt;
# - strace, with apt: the USB tests make libusb fail to start with it (no USB subsystem);
# - cflib (Bitcraze's Python library), pinned, with pip: the lab_cflib test flies
#   `flockd lab` with it (python3 and pip come from apt when missing);
# - the python `mcap` reader, `mcap-protobuf-support`, `jsonschema` and Foxglove's published
#   protobuf schemas (`foxglove-schemas-protobuf`), pinned, with pip, and Foxglove's official
#   JSON schemas (npm package @foxglove/schemas, pinned) under $FLOCKD_TOOLS_DIR
#   (default ~/.cache/flockd): the record_foxglove test checks recordings with them;
# - Foxglove's WebSocket protocol client (npm @foxglove/ws-protocol, pinned, over the npm
#   `ws` package) and npm `protobufjs` under $FLOCKD_TOOLS_DIR/foxglove-ws-client: the
#   live_foxglove test watches `flockd`'s live view with them
#   (scripts/foxglove_live_client.js);
# - Zenoh's Python API (PyPI eclipse-zenoh, pinned to the zenoh crate's version), with pip:
#   the zenoh_python test reads a station's messages with it (scripts/zenoh_swarm_client.py).
# Does nothing for what is already present; uses sudo only when not running as root.
set -euo pipefail
CFLIB_VERSION=0.1.34
MCAP_PY_VERSION=1.6.0
JSONSCHEMA_VERSION=4.26.0
MCAP_PROTOBUF_VERSION=0.6.0
FOXGLOVE_SCHEMAS_PROTOBUF_VERSION=0.4.0
FOXGLOVE_SCHEMAS_VERSION=2.1.0
FOXGLOVE_WS_PROTOCOL_VERSION=0.8.0
WS_VERSION=8.18.3
PROTOBUFJS_VERSION=7.5.4
ZENOH_PY_VERSION=1.10.2
TOOLS_DIR="${FLOCKD_TOOLS_DIR:-$HOME/.cache/flockd}"
as_root=()
if [ "$(id -u)" != "0" ]; then as_root=(sudo); fi
apt_updated=0
apt_install() {
  if [ "$apt_updated" = 0 ]; then
    "${as_root[@]}" apt-get update
    apt_updated=1
  fi
  "${as_root[@]}" apt-get install -y "$@"
}

if ! pkg-config --exists libusb-1.0 libudev 2>/dev/null; then
  apt_install libusb-1.0-0-dev libudev-dev pkg-config
fi
if ! command -v strace >/dev/null; then
  apt_install strace
fi

cflib_ok() {
  python3 - "$CFLIB_VERSION" <<'PY' 2>/dev/null
import sys
from importlib.metadata import version
import cflib.crtp  # noqa: F401 (its drivers import too)
sys.exit(0 if version("cflib") == sys.argv[1] else 1)
PY
}
if ! cflib_ok; then
  if ! command -v python3 >/dev/null || ! python3 -m pip --version >/dev/null 2>&1; then
    apt_install python3 python3-pip
  fi
  # Debian's own python3 refuses system-wide pip installs unless told otherwise.
  python3 -m pip install --quiet "cflib==$CFLIB_VERSION" ||
    python3 -m pip install --quiet --break-system-packages "cflib==$CFLIB_VERSION"
  cflib_ok
fi

pip_install() {
  python3 -m pip install --quiet "$@" ||
    python3 -m pip install --quiet --break-system-packages "$@"
}
recording_tools_ok() {
  python3 - "$MCAP_PY_VERSION" "$JSONSCHEMA_VERSION" "$MCAP_PROTOBUF_VERSION" \
    "$FOXGLOVE_SCHEMAS_PROTOBUF_VERSION" <<'PY' 2>/dev/null
import sys
from importlib.metadata import version
import mcap.reader, jsonschema, zstandard, lz4  # noqa: F401
import mcap_protobuf.decoder, foxglove_schemas_protobuf.SceneUpdate_pb2  # noqa: F401
names = ("mcap", "jsonschema", "mcap-protobuf-support", "foxglove-schemas-protobuf")
sys.exit(0 if tuple(version(n) for n in names) == tuple(sys.argv[1:]) else 1)
PY
}
if ! recording_tools_ok; then
  pip_install "mcap==$MCAP_PY_VERSION" "jsonschema==$JSONSCHEMA_VERSION" zstandard lz4 \
    "mcap-protobuf-support==$MCAP_PROTOBUF_VERSION" \
    "foxglove-schemas-protobuf==$FOXGLOVE_SCHEMAS_PROTOBUF_VERSION"
  recording_tools_ok
fi
zenoh_py_ok() {
  python3 - "$ZENOH_PY_VERSION" <<'PY' 2>/dev/null
import sys
from importlib.metadata import version
import zenoh  # noqa: F401
sys.exit(0 if version("eclipse-zenoh") == sys.argv[1] else 1)
PY
}
if ! zenoh_py_ok; then
  pip_install "eclipse-zenoh==$ZENOH_PY_VERSION"
  zenoh_py_ok
fi
schemas_pkg="$TOOLS_DIR/foxglove-schemas/node_modules/@foxglove/schemas/package.json"
if ! grep -q "\"version\": \"$FOXGLOVE_SCHEMAS_VERSION\"" "$schemas_pkg" 2>/dev/null; then
  if ! command -v npm >/dev/null; then
    apt_install nodejs npm
  fi
  mkdir -p "$TOOLS_DIR/foxglove-schemas"
  npm install --silent --no-audit --no-fund --prefix "$TOOLS_DIR/foxglove-schemas" \
    "@foxglove/schemas@$FOXGLOVE_SCHEMAS_VERSION"
fi
ws_client_dir="$TOOLS_DIR/foxglove-ws-client/node_modules"
if ! grep -q "\"version\": \"$FOXGLOVE_WS_PROTOCOL_VERSION\"" "$ws_client_dir/@foxglove/ws-protocol/package.json" 2>/dev/null ||
  ! grep -q "\"version\": \"$WS_VERSION\"" "$ws_client_dir/ws/package.json" 2>/dev/null ||
  ! grep -q "\"version\": \"$PROTOBUFJS_VERSION\"" "$ws_client_dir/protobufjs/package.json" 2>/dev/null; then
  if ! command -v npm >/dev/null; then
    apt_install nodejs npm
  fi
  mkdir -p "$TOOLS_DIR/foxglove-ws-client"
  npm install --silent --no-audit --no-fund --prefix "$TOOLS_DIR/foxglove-ws-client" \
    "@foxglove/ws-protocol@$FOXGLOVE_WS_PROTOCOL_VERSION" "ws@$WS_VERSION" \
    "protobufjs@$PROTOBUFJS_VERSION"
fi
