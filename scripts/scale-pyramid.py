#!/usr/bin/env python3
"""Writes a synthetic OME-Zarr 0.5 pyramid (Zarr v3, uint16, gzip level 1 chunks) of any size,
chunk by chunk, never holding more than one chunk: the multiscale scale bench's input
(scripts/scale-multiscale.sh). Not committed; a 4096 x 4096 x 512 store is 16 GiB of voxels.

    pip install zarr==3.1.6 numcodecs==0.16.6
    python3 scripts/scale-pyramid.py OUT.zarr NX NY NZ [CHUNK]

Each level samples the same smooth field at its voxel centres (a head-like ball with a shell
in a gentle ramp; level L's voxel i covers level 0's voxels 2^L i .. 2^L (i + 1)), so the levels
are views of one image, not means of each other.
"""
import json
import sys
import time

import numpy as np
import zarr
from zarr.codecs import BytesCodec, GzipCodec


def field(x, y, z, n):
    """Level-0 voxel coordinates (float arrays) to uint16 values."""
    cx, cy, cz = (n[0] - 1) / 2, (n[1] - 1) / 2, (n[2] - 1) / 2
    r = np.sqrt(((x - cx) / (n[0] / 2.2)) ** 2 + ((y - cy) / (n[1] / 2.2)) ** 2 + ((z - cz) / (n[2] / 2.2)) ** 2)
    brain = 1000.0 * np.exp(-((r / 0.7) ** 8)) * (1.0 + 0.05 * np.sin(x / 37.0) * np.cos(y / 29.0))
    skull = 2500.0 * np.exp(-(((r - 0.82) / 0.04) ** 2))
    ramp = 20.0 * z / n[2]
    v = brain + skull + ramp
    return np.clip(np.broadcast_to(v, np.broadcast_shapes(x.shape, y.shape, z.shape)), 0, 65535).astype("<u2")


def main():
    out, nx, ny, nz = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    chunk = int(sys.argv[5]) if len(sys.argv) > 5 else 128
    n = (nx, ny, nz)
    root = zarr.open_group(out, mode="w", zarr_format=3)
    levels = []
    dims = n
    while True:
        levels.append(dims)
        if max(dims) <= chunk:
            break
        dims = tuple((d + 1) // 2 for d in dims)
    started = time.time()
    for level, (lx, ly, lz) in enumerate(levels):
        f = 2 ** level
        c = (min(chunk, lz), min(chunk, ly), min(chunk, lx))
        arr = root.create_array(str(level), shape=(lz, ly, lx), chunks=c, dtype="<u2", fill_value=0,
                                serializer=BytesCodec(), compressors=[GzipCodec(level=1)], dimension_names=["z", "y", "x"])
        for z0 in range(0, lz, c[0]):
            for y0 in range(0, ly, c[1]):
                for x0 in range(0, lx, c[2]):
                    z1, y1, x1 = min(z0 + c[0], lz), min(y0 + c[1], ly), min(x0 + c[2], lx)
                    zz = np.arange(z0, z1, dtype=np.float32)[:, None, None]
                    yy = np.arange(y0, y1, dtype=np.float32)[None, :, None]
                    xx = np.arange(x0, x1, dtype=np.float32)[None, None, :]
                    # The level's voxel centre in level-0 coordinates.
                    arr[z0:z1, y0:y1, x0:x1] = field((xx + 0.5) * f - 0.5, (yy + 0.5) * f - 0.5, (zz + 0.5) * f - 0.5, n)
        print(f"level {level}: {lx} x {ly} x {lz} written ({time.time() - started:.0f} s)", flush=True)
    datasets = [{"path": str(l), "coordinateTransformations": [
        {"type": "scale", "scale": [2.0 ** l] * 3},
        {"type": "translation", "translation": [(2.0 ** l - 1) / 2] * 3}]} for l in range(len(levels))]
    axes = [{"name": a, "type": "space", "unit": "millimeter"} for a in "zyx"]
    root.attrs["ome"] = {"version": "0.5", "multiscales": [{"name": "synthetic", "axes": axes, "datasets": datasets}],
                         "omero": {"channels": [{"window": {"min": 0, "max": 3600, "start": 0, "end": 3600}}]}}
    print(json.dumps({"levels": levels, "seconds": round(time.time() - started, 1)}))


if __name__ == "__main__":
    main()
