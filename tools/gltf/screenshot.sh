#!/usr/bin/env bash
# Renders a .glb scene to a PNG with three.js in headless Chromium (how
# docs/images/demo_scene_glb.png was made). Needs Debian's chromium and npm (three.js is fetched
# into a temporary folder, never committed).
#   tools/gltf/screenshot.sh SCENE.glb OUT.png [azimuth_rad] [elevation_rad] [distance_in_scene_sizes]
# e.g. shapegrasp demo --out /tmp/demo && cd /tmp/demo && shapegrasp export --grasps grasps.json \
#   --mesh mesh.ply --truth gt_mesh.ply --cloud cloud.ply --top 1 --out one.glb && \
#   tools/gltf/screenshot.sh /tmp/demo/one.glb shot.png 4.0 0.5 1.3
set -euo pipefail
glb=$(realpath "$1"); out=$(realpath -m "$2"); az=${3:-4.0}; el=${4:-0.5}; d=${5:-1.3}
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d); trap 'kill ${server:-0} 2>/dev/null || true; rm -rf "$work"' EXIT
cp "$here/index.html" "$work/" && cp "$glb" "$work/scene.glb"
(cd "$work" && npm init -y >/dev/null && npm install --silent three@0.170.0 >/dev/null)
port=$((20000 + RANDOM % 20000))
(cd "$work" && exec python3 -m http.server "$port" --bind 127.0.0.1 >/dev/null 2>&1) & server=$!
sleep 1
chromium --headless=new --no-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader \
  --window-size=960,640 --virtual-time-budget=15000 --screenshot="$out" \
  "http://127.0.0.1:$port/index.html?f=scene.glb&az=$az&el=$el&d=$d" 2>/dev/null
echo "wrote $out"
