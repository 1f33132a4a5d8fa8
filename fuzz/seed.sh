#!/usr/bin/env bash
# Seeds fuzz/corpus/<target>/ from the bundled assets (run from the repository root).
# The .mcc seed is made by `marionette compress` (needs the release binary built).
set -euo pipefail
c=fuzz/corpus
mkdir -p $c/gltf $c/bvh $c/aseprite $c/mdd $c/pc2 $c/mcc $c/timeline $c/graph
# glTF: small seeds only (executions per second fall with seed size): the bundled .gltf
# files packed with their buffers into self-contained .glb files, and the small .glb assets.
for f in assets/gltf/*.gltf $(find assets/gltf -mindepth 2 -name '*.gltf'); do
  python3 fuzz/small_glb.py "$f" "$c/gltf/$(basename "$f" .gltf).glb"
done
find assets/gltf -maxdepth 1 -name '*.glb' -size -64k -exec cp {} $c/gltf/ \;
# Keep BVH seeds small: the head of each file with a short MOTION block.
for f in assets/bvh/*.bvh; do
  awk '/^Frames:/{print "Frames: 3"; next} {print} /^Frame Time/{n=1; next} n{if(++k>=3) exit}' "$f" > "$c/bvh/$(basename "$f")"
done
cp assets/sprites/*.json $c/aseprite/
head -c 4096 assets/pointcache/cloth.mdd > $c/mdd/cloth_head.mdd
printf 'POINTCACHE2\0\1\0\0\0\2\0\0\0\0\0\0\0\0\0\200\77\1\0\0\0%024d' 0 > $c/pc2/tiny.pc2
# .mcc seeds: small containers (a 3-frame BVH, glTF clips) and the committed fixtures of
# every container version, each prefixed with the target's mode byte (0: as is, 1: length
# and checksum fixed), and their bare MRNC buffers with mode byte 2.
bin=${MARIONETTE_BIN:-target/release/marionette}
tmp=$(mktemp -d)
"$bin" compress "$c/bvh/131_03.bvh" --out "$tmp/131_03.mcc" >/dev/null
"$bin" compress assets/gltf/Fox.glb --clip Walk --out "$tmp/walk.mcc" >/dev/null
"$bin" compress assets/gltf/AnimatedMorphCube.glb --out "$tmp/cube.mcc" >/dev/null
"$bin" compress assets/gltf/InterpolationTest.glb --out "$tmp/interp.mcc" >/dev/null
cp crates/marionette-core/tests/fixtures/mcc/*.mcc "$tmp/"
python3 - "$tmp" "$c/mcc" <<'PY'
import os, struct, sys
src, out = sys.argv[1], sys.argv[2]
for f in os.listdir(src):
    b = open(os.path.join(src, f), 'rb').read()
    for mode in (0, 1):
        open(f'{out}/{f}.{mode}', 'wb').write(bytes([mode]) + b)
    i, k = b.find(b'MRNC'), 0
    while i >= 0:
        n = struct.unpack_from('<I', b, i + 8)[0]
        open(f'{out}/{f}.buffer{k}', 'wb').write(bytes([2]) + b[i:i + n])
        i, k = b.find(b'MRNC', i + 4), k + 1
PY
rm -r "$tmp"
cp assets/timelines/*.toml $c/timeline/
# Graph seeds: the graph file, a NUL byte, its inputs file.
for g in assets/graphs/*.toml; do
  case "$g" in *.inputs.toml) continue ;; esac
  { cat "$g"; printf '\0'; cat "${g%.toml}.inputs.toml" 2>/dev/null || true; } > "$c/graph/$(basename "$g")"
done
