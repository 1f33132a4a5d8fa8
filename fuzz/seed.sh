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
bin=${MARIONETTE_BIN:-target/release/marionette}
for f in assets/bvh/131_03.bvh; do
  "$bin" compress "$c/bvh/$(basename "$f")" --out "$c/mcc/$(basename "$f" .bvh).mcc" >/dev/null
done
cp assets/timelines/*.toml $c/timeline/
# Graph seeds: the graph file, a NUL byte, its inputs file.
for g in assets/graphs/*.toml; do
  case "$g" in *.inputs.toml) continue ;; esac
  { cat "$g"; printf '\0'; cat "${g%.toml}.inputs.toml" 2>/dev/null || true; } > "$c/graph/$(basename "$g")"
done
