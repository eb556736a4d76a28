#!/usr/bin/env python3
"""Writes the JPEG 2000 and JPEG-LS test frames of formats/tests/readers/codecs.rs with
independent encoders (imagecodecs: OpenJPEG and CharLS), so the reader is tested against files it
did not write. Run once; the frames are committed (a few KiB):

    pip install imagecodecs==2026.3.6 && python3 scripts/codec-fixtures.py

Each frame's pixels follow a formula the Rust test computes too (`pattern` below, `pattern` there);
a lossy frame also gets the encoder library's own decode (`.raw`, little-endian) to compare with.
"""
import pathlib

import imagecodecs
import numpy as np

OUT = pathlib.Path(__file__).resolve().parent.parent / "formats/tests/fixtures/codecs"
ROWS, COLS = 32, 40


def pattern(kind):
    j, i = np.mgrid[0:ROWS, 0:COLS]
    if kind == "s16":  # signed 16-bit CT in HU: -1024..3071, edges and a gradient
        return (((i * 37 + j * 91 + (i * j) % 53) % 4096) - 1024).astype("<i2")
    if kind == "u12":  # unsigned 12-bit
        return ((i * 53 + j * 29 + (i * j) % 97) % 4096).astype("<u2")
    if kind == "u8":
        return ((i * 7 + j * 13) % 256).astype("u1")
    if kind == "runs":  # 12-bit with flat regions (JPEG-LS run mode): air, a flat disc, a ripple
        inside = (i - 20) ** 2 + (j - 16) ** 2 < 14**2
        v = np.where(inside, np.where(i < 20, 2000, 1000 + (i * j) % 17), 0)
        v = np.where((i * 31 + j * 17) % 101 == 0, 4095, v)  # isolated bright pixels break runs
        return v.astype("<u2")
    raise ValueError(kind)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for kind in ["s16", "u12", "u8", "runs"]:
        px = pattern(kind)
        bits = {"s16": 16, "u12": 12, "u8": 8, "runs": 12}[kind]
        lossless = imagecodecs.jpeg2k_encode(px, level=0, codecformat="J2K", reversible=True, bitspersample=bits)
        (OUT / f"{kind}-lossless.j2k").write_bytes(lossless)
        assert np.array_equal(imagecodecs.jpeg2k_decode(lossless), px), kind
        lossy = imagecodecs.jpeg2k_encode(px, level=40, codecformat="J2K", reversible=False, bitspersample=bits)
        (OUT / f"{kind}-lossy.j2k").write_bytes(lossy)
        (OUT / f"{kind}-lossy.j2k.raw").write_bytes(imagecodecs.jpeg2k_decode(lossy).astype(px.dtype).tobytes())
        if kind != "s16":  # CharLS takes unsigned samples (DICOM stores signed JPEG-LS as their bits)
            jls = imagecodecs.jpegls_encode(px)
            (OUT / f"{kind}-lossless.jls").write_bytes(jls)
            assert np.array_equal(imagecodecs.jpegls_decode(jls), px), kind
            near = imagecodecs.jpegls_encode(px, level=2)
            (OUT / f"{kind}-near2.jls").write_bytes(near)
            (OUT / f"{kind}-near2.jls.raw").write_bytes(imagecodecs.jpegls_decode(near).astype(px.dtype).tobytes())
        else:
            bits16 = px.view("<u2")
            jls = imagecodecs.jpegls_encode(bits16)
            (OUT / f"{kind}-lossless.jls").write_bytes(jls)
            assert np.array_equal(imagecodecs.jpegls_decode(jls), bits16), kind
    for p in sorted(OUT.iterdir()):
        print(p.name, p.stat().st_size)


if __name__ == "__main__":
    main()
