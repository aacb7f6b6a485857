#!/usr/bin/env python3
"""Rewrite a navmem .safetensors checkpoint with every F32 tensor as F16 (metadata kept),
like the `best_f16.safetensors` a training run writes for its best checkpoint; for
shipping another checkpoint (e.g. a run's `last.safetensors`). Standard library only.

usage: tools/to_f16.py IN.safetensors OUT.safetensors
"""
import json
import os
import struct
import sys


def main(src, dst):
    with open(src, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        data = f.read()
    out_header, chunks, offset = {}, [], 0
    names = sorted((k for k in header if k != "__metadata__"), key=lambda k: header[k]["data_offsets"][0])
    for k in names:
        t = header[k]
        a, b = t["data_offsets"]
        raw = data[a:b]
        if t["dtype"] == "F32":
            vals = struct.unpack(f"<{len(raw) // 4}f", raw)
            raw = struct.pack(f"<{len(vals)}e", *vals)
            t = dict(t, dtype="F16")
        out_header[k] = dict(t, data_offsets=[offset, offset + len(raw)])
        chunks.append(raw)
        offset += len(raw)
    if "__metadata__" in header:
        out_header["__metadata__"] = header["__metadata__"]
    hb = json.dumps(out_header, separators=(",", ":")).encode()
    hb += b" " * (-len(hb) % 8)
    tmp = dst + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(hb)) + hb + b"".join(chunks))
    os.replace(tmp, dst)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
