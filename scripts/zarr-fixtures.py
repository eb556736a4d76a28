#!/usr/bin/env python3
"""Writes the Zarr and OME-Zarr test stores of formats/tests/readers/zarr.rs with an independent
writer (zarr-python and numcodecs), so the reader is tested against stores it did not write. Run
once; the zipped stores are committed (a few KiB each):

    pip install zarr==3.1.6 numcodecs==0.16.6 && python3 scripts/zarr-fixtures.py

Each array's values follow `pattern` below, which the Rust test computes too (`pattern` there).
"""
import json
import pathlib
import shutil
import tempfile
import zipfile

import numcodecs
import numpy as np
import zarr
from zarr.codecs import BloscCodec, BytesCodec, Crc32cCodec, GzipCodec, ShardingCodec, TransposeCodec, ZstdCodec

OUT = pathlib.Path(__file__).resolve().parent.parent / "formats/tests/fixtures/zarr"


def pattern(shape, dtype, offset=0):
    """C order over `shape` (..., z, y, x): x*7 + y*13 + z*29 + (x*y*z) % 11 + lead*101, mod 4096."""
    idx = np.indices(shape)
    x, y, z = idx[-1], idx[-2], idx[-3]
    lead = sum(idx[k] * 101 for k in range(len(shape) - 3))
    v = (x * 7 + y * 13 + z * 29 + (x * y * z) % 11 + lead) % 4096 + offset
    if np.dtype(dtype).kind == "f":
        return (v * 0.25).astype(dtype)
    return v.astype(dtype)


def zip_store(folder, name):
    with zipfile.ZipFile(OUT / name, "w", zipfile.ZIP_STORED) as z:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(folder).as_posix())


def ngff_04(axes_units, scales, translation):
    axes = [{"name": n, "type": "space", "unit": axes_units} for n in "zyx"]
    datasets = [
        {"path": str(i), "coordinateTransformations": [{"type": "scale", "scale": s}, {"type": "translation", "translation": t}]}
        for i, (s, t) in enumerate(zip(scales, translation))
    ]
    return {"multiscales": [{"version": "0.4", "name": "fixture", "axes": axes, "datasets": datasets}]}


def v2_pyramid(tmp):
    """NGFF 0.4 on Zarr v2: uint16 13x17x20 in 8^3 chunks, blosc LZ4 with byte shuffle; level 1."""
    d = tmp / "v2-ngff04"
    root = zarr.open_group(str(d), mode="w", zarr_format=2)
    a0 = pattern((13, 17, 20), "<u2")
    comp = numcodecs.Blosc(cname="lz4", clevel=5, shuffle=numcodecs.Blosc.SHUFFLE)
    root.create_array("0", shape=a0.shape, chunks=(8, 8, 8), dtype="<u2", compressors=comp, fill_value=0)[:] = a0
    a1 = a0[::2, ::2, ::2].copy()
    root.create_array("1", shape=a1.shape, chunks=(8, 8, 8), dtype="<u2", compressors=comp, fill_value=0)[:] = a1
    root.attrs.update(ngff_04("micrometer", [[2.0, 0.5, 0.5], [4.0, 1.0, 1.0]], [[1.0, 2.0, 3.0], [2.0, 2.25, 3.25]]))
    zip_store(d, "v2-ngff04-blosc-lz4-shuffle.zip")


def v2_bare(tmp, name, dtype, shape, chunks, compressor, order="C", separator=".", offset=0):
    d = tmp / name
    a = pattern(shape, dtype, offset)
    arr = zarr.create_array(
        str(d), shape=shape, chunks=chunks, dtype=dtype, compressors=compressor, order=order,
        zarr_format=2, fill_value=0, chunk_key_encoding={"name": "v2", "separator": separator},
    )
    arr[:] = a
    zip_store(d, name + ".zip")


def v3_ngff05_sharded(tmp):
    """NGFF 0.5 on Zarr v3: t, c, z, y, x = 1, 2, 16, 16, 24; shards of 16^3 in 8^3 inner chunks
    (zstd, crc32c index); one 8^3 region all fill, so it is never written."""
    d = tmp / "v3-ngff05"
    root = zarr.open_group(str(d), mode="w", zarr_format=3)
    a = pattern((1, 2, 16, 16, 24), "<u2")
    a[:, :, 8:16, 0:8, 0:8] = 7  # the fill value: that inner chunk is not stored
    arr = root.create_array(
        "0", shape=a.shape, chunks=(1, 1, 8, 8, 8), shards=(1, 1, 16, 16, 16), dtype="<u2",
        compressors=ZstdCodec(level=3, checksum=True), fill_value=7, dimension_names=["t", "c", "z", "y", "x"],
        config={"write_empty_chunks": False},
    )
    arr[:] = a
    axes = [{"name": "t", "type": "time", "unit": "second"}, {"name": "c", "type": "channel"}] + [
        {"name": n, "type": "space", "unit": "millimeter", "orientation": {"type": "anatomical", "value": v}}
        for n, v in zip("zyx", ["inferior-to-superior", "anterior-to-posterior", "left-to-right"])
    ]
    ms = {"name": "sharded", "axes": axes, "datasets": [
        {"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [1.0, 1.0, 1.5, 0.75, 0.5]},
                                                    {"type": "translation", "translation": [0.0, 0.0, -10.0, 20.0, 5.0]}]}]}
    root.attrs["ome"] = {"version": "0.5", "multiscales": [ms]}
    zip_store(d, "v3-ngff05-sharded-zstd.zip")


def v3_bare(tmp, name, dtype, shape, chunks, codecs_before, serializer, compressors, offset=0):
    d = tmp / name
    a = pattern(shape, dtype, offset)
    arr = zarr.create_array(
        str(d), shape=shape, chunks=chunks, dtype=dtype, filters=codecs_before, serializer=serializer,
        compressors=compressors, zarr_format=3, fill_value=0,
    )
    arr[:] = a
    zip_store(d, name + ".zip")


def main():
    if OUT.exists():
        shutil.rmtree(OUT)
    OUT.mkdir(parents=True)
    with tempfile.TemporaryDirectory() as t:
        tmp = pathlib.Path(t)
        v2_pyramid(tmp)
        v2_bare(tmp, "v2-blosc-blosclz-bitshuffle-f4-forder", "<f4", (9, 10, 11), (4, 5, 6),
                numcodecs.Blosc(cname="blosclz", clevel=9, shuffle=numcodecs.Blosc.BITSHUFFLE), order="F")
        v2_bare(tmp, "v2-blosc-zstd-noshuffle-i2be-slash", ">i2", (10, 12, 14), (5, 12, 7),
                numcodecs.Blosc(cname="zstd", clevel=3, shuffle=numcodecs.Blosc.NOSHUFFLE), separator="/", offset=-1024)
        v2_bare(tmp, "v2-blosc-zlib-shuffle-u2-big", "<u2", (24, 24, 24), (24, 24, 24),
                numcodecs.Blosc(cname="zlib", clevel=5, shuffle=numcodecs.Blosc.SHUFFLE, blocksize=4096))
        v2_bare(tmp, "v2-gzip-u1", "|u1", (6, 7, 8), (3, 7, 5), numcodecs.GZip(level=6))
        v2_bare(tmp, "v2-zlib-i4", "<i4", (6, 7, 8), (6, 3, 3), numcodecs.Zlib(level=6), offset=-5)
        v2_bare(tmp, "v2-lz4-f8", "<f8", (5, 6, 7), (5, 6, 7), numcodecs.LZ4())
        v2_bare(tmp, "v2-zstd-u2-raw", "<u2", (5, 6, 7), (2, 3, 4), numcodecs.Zstd(level=1))
        v2_bare(tmp, "v2-uncompressed-u2", "<u2", (5, 6, 7), (2, 3, 4), None)
        v3_ngff05_sharded(tmp)
        v3_bare(tmp, "v3-transpose-bigendian-gzip-crc", "<u2", (7, 9, 11), (4, 4, 4),
                [TransposeCodec(order=[2, 0, 1])], BytesCodec(endian="big"), [GzipCodec(level=5), Crc32cCodec()])
        v3_bare(tmp, "v3-blosc-bitshuffle-f4", "<f4", (8, 8, 16), (8, 8, 16), [], BytesCodec(),
                [BloscCodec(cname="lz4", clevel=5, shuffle="bitshuffle", typesize=4)])
    for p in sorted(OUT.iterdir()):
        print(p.name, p.stat().st_size)


if __name__ == "__main__":
    main()
