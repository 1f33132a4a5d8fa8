#!/usr/bin/env python3
"""Packs a .gltf and its external .bin buffers into one self-contained .glb (fuzz seeds).

Usage: small_glb.py IN.gltf OUT.glb. Buffers are concatenated (4-byte aligned) into the
GLB's BIN chunk and the buffer views re-pointed; images keep their URIs (unreadable from
a slice, which the importer reports as a warning).
"""
import json, os, struct, sys

src, out = sys.argv[1], sys.argv[2]
doc = json.load(open(src))
base = os.path.dirname(src)
blob, starts = b"", []
for b in doc.get("buffers", []):
    uri = b.get("uri", "")
    data = open(os.path.join(base, uri), "rb").read() if uri and not uri.startswith("data:") else b""
    if uri.startswith("data:"):
        import base64
        data = base64.b64decode(uri.split(",", 1)[1])
    blob += b"\0" * (-len(blob) % 4)
    starts.append(len(blob))
    blob += data
for v in doc.get("bufferViews", []):
    v["byteOffset"] = v.get("byteOffset", 0) + starts[v["buffer"]]
    v["buffer"] = 0
doc["buffers"] = [{"byteLength": len(blob)}]
js = json.dumps(doc, separators=(",", ":")).encode()
js += b" " * (-len(js) % 4)
blob += b"\0" * (-len(blob) % 4)
body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(blob), 0x004E4942) + blob
open(out, "wb").write(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
