#!/usr/bin/env python3
"""Writes the small synthetic seed inputs of every fuzz target into fuzz/seeds/<target>/.

Run from anywhere: `python3 fuzz/seeds/make.py`. The outputs are committed (a few kB in all);
scripts/fuzz.sh adds the headers of the real volumes of ../shared/data when present.
"""
import gzip, io, json, os, struct, zipfile, zlib

HERE = os.path.dirname(os.path.abspath(__file__))
seeds = {}

def add(target, name, data):
    seeds.setdefault(target, []).append((name, data if isinstance(data, bytes) else data.encode()))

def gz(b):
    return gzip.compress(b, mtime=0)

u8 = bytes(range(8))
# NRRD
base = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\n"
add("nrrd", "raw", base + "encoding: raw\nspacings: 1 1 2\ncontent: t\n\n" + u8.decode("latin1"))
add("nrrd", "gzip", (base + "encoding: gzip\n\n").encode() + gz(u8))
add("nrrd", "ascii", base + "encoding: ascii\n\n0 1 2 3 4 5 6 7\n")
add("nrrd", "hex", base + "encoding: hex\n\n0001020304050607\n")
add("nrrd", "short_be", "NRRD0005\ntype: short\ndimension: 3\nsizes: 2 2 1\nendian: big\nencoding: raw\nbyte skip: -1\n\n" + "\x00\x01\xff\xfe\x00\x02\x00\x03")
add("nrrd", "detached", base + "encoding: raw\nline skip: 1\nbyte skip: 0\ndata file: d.raw\n")
add("nrrd", "list", base + "encoding: raw\ndata file: LIST\na.raw\nb.raw\n")
add("nrrd", "pattern", base + "encoding: raw\ndata file: s%03d.raw 1 2 1\n")
add("nrrd", "attack_pattern", base + "encoding: raw\ndata file: s%d.raw 0 -9223372036854775808 -1\n")
add("nrrd", "4d_dirs", "NRRD0004\ntype: float\ndimension: 4\nsizes: 1 2 2 2\nendian: little\nencoding: raw\nspace dimension: 3\nspace directions: none (0.5,0,0) (0,0.5,0.1) (0,0,2)\nkinds: list domain domain domain\nkey:=value\n\n" + "\x00" * 32)
# NIfTI
def nifti(dims, code, bitpix, data, endian="<", pixdim=(1.0, 1.0, 1.0), slope=0.0, inter=0.0, vox=352.0, ndim=None):
    e = endian
    h = bytearray(352)
    struct.pack_into(e + "i", h, 0, 348)
    d = [ndim or len(dims)] + list(dims) + [1] * (7 - len(dims))
    struct.pack_into(e + "8h", h, 40, *d)
    struct.pack_into(e + "hh", h, 70, code, bitpix)
    struct.pack_into(e + "4f", h, 76, 1.0, *pixdim)
    struct.pack_into(e + "fff", h, 108, vox, slope, inter)
    h[148:152] = b"seed"
    h[344:348] = b"n+1\0"
    return bytes(h) + data
add("nifti", "u8", nifti([2, 2, 2], 2, 8, u8))
add("nifti", "u8_gz", gz(nifti([2, 2, 2], 2, 8, u8)))
add("nifti", "i16_be_scaled", nifti([2, 2, 1], 4, 16, struct.pack(">4h", -1, 2, 3, 4), ">", slope=2.0, inter=1.0))
add("nifti", "f32_4d", nifti([2, 1, 1, 2], 16, 32, struct.pack("<4f", 0.5, 1, 2, 3)))
# MetaImage
mh = "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementSpacing = 1 1 1.5\n"
add("metaimage", "local", mh + "ElementType = MET_UCHAR\nElementDataFile = LOCAL\n" + u8.decode("latin1"))
add("metaimage", "zlib", (mh + "ElementType = MET_UCHAR\nCompressedData = True\nCompressedDataSize = 16\nElementDataFile = LOCAL\n").encode() + zlib.compress(u8))
add("metaimage", "ascii", mh + "ElementType = MET_SHORT\nBinaryData = False\nElementDataFile = LOCAL\n0 1 2 3 -4 5 6 7\n")
add("metaimage", "detached", mh + "TransformMatrix = 0 1 0 1 0 0 0 0 1\nElementByteOrderMSB = True\nHeaderSize = -1\nElementType = MET_USHORT\nElementDataFile = d.raw\n")
# legacy VTK
vh = "# vtk DataFile Version 3.0\nseed\n{mode}\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2 2 2\nORIGIN 0 0 0\nSPACING 1 1 2\nPOINT_DATA 8\nSCALARS s {ty} 1\nLOOKUP_TABLE default\n"
add("vtk_legacy", "binary", vh.format(mode="BINARY", ty="float").encode() + struct.pack(">8f", *range(8)))
add("vtk_legacy", "ascii", vh.format(mode="ASCII", ty="unsigned_char") + "0 1 2 3 4 5 6 7\n")
# vtk.js
idx = {"vtkClass": "vtkImageData", "extent": [0, 1, 0, 1, 0, 1], "spacing": [1, 1, 2], "origin": [0, 0, 0],
       "direction": [1, 0, 0, 0, 1, 0, 0, 0, 1], "metadata": {"name": "seed"},
       "pointData": {"arrays": [{"data": {"numberOfComponents": 1, "name": "s", "dataType": "Uint8Array",
                                          "ref": {"id": "s", "basepath": "data", "encode": "LittleEndian", "registration": "setScalars"}, "size": 8}}]}}
add("vtkjs", "raw", json.dumps(idx).encode() + b"\0" + u8)
add("vtkjs", "gz", json.dumps(idx).encode() + b"\0" + gz(u8))
# npy / npz
def npy(descr, shape, data, version=1, fortran=False):
    d = "{'descr': '%s', 'fortran_order': %s, 'shape': (%s), }" % (descr, "True" if fortran else "False", ", ".join(map(str, shape)))
    pre = 10 if version == 1 else 12
    while (pre + len(d) + 1) % 64:
        d += " "
    d += "\n"
    ln = struct.pack("<H", len(d)) if version == 1 else struct.pack("<I", len(d))
    return b"\x93NUMPY" + bytes([version, 0]) + ln + d.encode() + data
add("npy", "u1", npy("|u1", [2, 2, 2], u8))
add("npy", "f4_v2_fortran", npy("<f4", [2, 1, 1], struct.pack("<2f", 1, 2), 2, True))
add("npy", "b1", npy("|b1", [2, 2, 2], bytes([0, 1] * 4)))
add("npy", "attack_descr", npy("é4", [2, 2, 2], u8))
def npz(entries, method):
    b = io.BytesIO()
    with zipfile.ZipFile(b, "w", method) as z:
        for n, d in entries:
            z.writestr(zipfile.ZipInfo(n, (1980, 1, 1, 0, 0, 0)), d, compress_type=method)
    return b.getvalue()
add("npz", "stored", npz([("arr_0.npy", npy("<i2", [2, 2, 2], struct.pack("<8h", *range(-4, 4))))], zipfile.ZIP_STORED))
add("npz", "deflated_two", npz([("a.npy", npy("|u1", [2, 2, 2], u8)), ("b.npy", npy("<f8", [1, 1, 1], struct.pack("<d", 1)))], zipfile.ZIP_DEFLATED))
# raw: 8 layout bytes (dims-1 each mod 16, type index, endian bit, header bytes, spacing exps) + data
add("raw", "u8", bytes([1, 1, 1, 1, 0, 0, 0, 127]) + u8)
add("raw", "u16_be_gz", bytes([1, 1, 0, 3, 1, 2, 2, 127]) + gz(b"\0\0" + bytes(8)))
add("raw", "f32", bytes([0, 0, 1, 8, 0, 0, 0, 127]) + struct.pack("<2f", 1, 2))
# gzip framing
add("gzip", "nifti", gz(nifti([4, 4, 4], 2, 8, bytes(64))))
add("gzip", "u16_members", gz(bytes(64)) + gz(bytes(64)))
add("gzip", "short", gz(bytes(10)))
# detection: first byte picks the name (index into NAMES of the target)
for i, (t, name) in enumerate([("nrrd", "raw"), ("nifti", "u8_gz"), ("metaimage", "local"), ("vtk_legacy", "binary"),
                               ("npy", "u1"), ("npz", "stored"), ("raw", "u8")]):
    data = dict(seeds[t])[name]
    if t == "raw":
        data = data[8:]
    add("detect", f"{t}_{name}", bytes([[1, 4, 5, 7, 12, 13, 10][i]]) + data)
add("detect", "vtkjs", bytes([8]) + json.dumps(idx).encode())
# DICOM: explicit VR LE slices (a 2-slice series: count byte 1 = two files of equal length),
# implicit VR LE, RLE with an undefined-length sequence, and a zip of two slices.
def dcm_el(g, e, vr, value, explicit=True):
    if not explicit:
        return struct.pack("<HHI", g, e, len(value)) + value
    if vr in ("OB", "OW", "SQ", "UN", "UT"):
        return struct.pack("<HH2sHI", g, e, vr.encode(), 0, len(value)) + value
    return struct.pack("<HH2sH", g, e, vr.encode(), len(value)) + value
def dcm_s(text, pad=b" "):
    b = text.encode()
    return b + pad if len(b) % 2 else b
def dicom(z, ts="1.2.840.10008.1.2.1", explicit=True, pixels=None, seq=False, position=None):
    us = lambda v: struct.pack("<H", v)
    at = "0\\0\\%g" % z if position is None else "%.3f\\%.3f\\%.3f" % position
    ds = b"".join([
        dcm_el(0x0008, 0x0060, "CS", dcm_s("CT"), explicit),
        dcm_el(0x0020, 0x000E, "UI", dcm_s("1.2.3", b"\0"), explicit),
        dcm_el(0x0020, 0x0032, "DS", dcm_s(at), explicit),
        dcm_el(0x0020, 0x0037, "DS", dcm_s("1\\0\\0\\0\\1\\0"), explicit),
        dcm_el(0x0028, 0x0002, "US", us(1), explicit),
        dcm_el(0x0028, 0x0004, "CS", dcm_s("MONOCHROME2"), explicit),
        dcm_el(0x0028, 0x0010, "US", us(2), explicit),
        dcm_el(0x0028, 0x0011, "US", us(2), explicit),
        dcm_el(0x0028, 0x0030, "DS", dcm_s("1\\1"), explicit),
        dcm_el(0x0028, 0x0100, "US", us(16), explicit),
        dcm_el(0x0028, 0x0101, "US", us(12), explicit),
        dcm_el(0x0028, 0x0103, "US", us(1), explicit),
        dcm_el(0x0028, 0x1052, "DS", dcm_s("-1024"), explicit),
    ])
    if seq:
        ds = struct.pack("<HH2sHI", 0x0008, 0x1140, b"SQ", 0, 0xFFFFFFFF) + struct.pack("<HHI", 0xFFFE, 0xE000, 0xFFFFFFFF) \
            + dcm_el(0x0028, 0x0010, "US", us(9)) + struct.pack("<HHI", 0xFFFE, 0xE00D, 0) + struct.pack("<HHI", 0xFFFE, 0xE0DD, 0) + ds
    if pixels is None:
        ds += dcm_el(0x7FE0, 0x0010, "OW", struct.pack("<4h", 1, 2, 3, -4), explicit)
    else:
        ds += struct.pack("<HH2sHI", 0x7FE0, 0x0010, b"OB", 0, 0xFFFFFFFF) + struct.pack("<HHI", 0xFFFE, 0xE000, 0) \
            + struct.pack("<HHI", 0xFFFE, 0xE000, len(pixels)) + pixels + struct.pack("<HHI", 0xFFFE, 0xE0DD, 0)
    meta = dcm_el(0x0002, 0x0010, "UI", dcm_s(ts, b"\0"))
    return bytes(128) + b"DICM" + dcm_el(0x0002, 0x0000, "UL", struct.pack("<I", len(meta))) + meta + ds
rle = struct.pack("<16I", 2, 64, 68, *([0] * 13)) + bytes([1, 0, 0x80, 0x80]) + bytes([3, 1, 2, 3, 4, 0x80])
add("dicom", "two_slices", bytes([1]) + dicom(0) + dicom(2.5))
# Three slices tilted 15 degrees (displaced along y by tan 15 per mm of z), 1 and 1.5 mm apart:
# resampled onto a grid along the normal (formats/src/dicom/regrid.rs). Equal lengths, so the
# target's even cut gives back the three files.
add("dicom", "tilted_uneven", bytes([2]) + b"".join(dicom(0, position=(0, 0.268 * z, z)) for z in (0.0, 1.0, 2.5)))
add("dicom", "implicit", bytes([0]) + dicom(0, "1.2.840.10008.1.2", explicit=False))
add("dicom", "rle_seq", bytes([0]) + dicom(0, "1.2.840.10008.1.2.5", pixels=rle + b"\0", seq=True))
zbuf = io.BytesIO()
with zipfile.ZipFile(zbuf, "w", zipfile.ZIP_DEFLATED) as zf:
    zf.writestr("a.dcm", dicom(0)); zf.writestr("b.dcm", dicom(1.5)); zf.writestr("README", "x")
add("dicom", "zip", bytes([0]) + zbuf.getvalue())
# VXCV
def vxcv(ty, dims, voxels):
    h = bytearray(64)
    h[0:4] = b"VXCV"
    struct.pack_into("<III", h, 4, 1, ty, dims[0])
    struct.pack_into("<II", h, 16, dims[1], dims[2])
    struct.pack_into("<5f", h, 24, 1, 1, 2, 0, 7)
    struct.pack_into("<IQ", h, 44, 64, len(voxels))
    return bytes(h) + voxels
add("vxcv", "u8", vxcv(0, [2, 2, 2], u8))
add("vxcv", "u16", vxcv(1, [2, 2, 1], struct.pack("<4H", 1, 2, 3, 65535)))
add("vxcv", "f32", vxcv(2, [2, 1, 1], struct.pack("<2f", 0.5, -1)))
# render parameters
for i, q in enumerate([
    "width=64&height=48&azimuth=30&elevation=-10&up=-z&zoom=1.5&projection=perspective&pipeline=fused&step=0.5",
    "pipeline=levoy&preset=ct-bone&shading=off&threshold=0.02&reconstruction=catmull-rom&jitter=true&empty_space=off",
    "quality=auto&budget_db=30&volume=phantom",
    "width=64&width=65",
]):
    add("params_query", f"q{i}", q)
tf = {"colour": [{"x": 0, "rgb": [0, 0, 0]}, {"x": 1, "rgb": [1, 0.5, 0.25]}],
      "opacity": [{"x": 0, "alpha": 0}, {"x": 0.5, "alpha": 0.8}], "gradient_opacity": None}
add("params_json", "tf", json.dumps({"width": 64, "height": 64, "pipeline": "fused", "transfer_function": tf}))
add("params_json", "plain", json.dumps({"azimuth": 10.5, "preset": "ramp", "jitter": True, "target": [0.1, 0.2, 0.3]}))

# Zarr: the committed test stores, as `KEY\0BYTES` records (the target's store framing) and one
# as the zip it is.
ZARR = os.path.join(HERE, "..", "..", "formats", "tests", "fixtures", "zarr")
for name in ["v2-gzip-u1.zip", "v2-blosc-blosclz-bitshuffle-f4-forder.zip", "v3-ngff05-sharded-zstd.zip",
             "v3-transpose-bigendian-gzip-crc.zip", "v2-ngff04-blosc-lz4-shuffle.zip"]:
    with zipfile.ZipFile(os.path.join(ZARR, name)) as z:
        records = [n.encode() + b"\0" + z.read(n) for n in sorted(z.namelist())]
    add("zarr", name.removesuffix(".zip"), b"\0\x01\0".join(records))
with open(os.path.join(ZARR, "v2-zstd-u2-raw.zip"), "rb") as f:
    add("zarr", "zipped", f.read())

for target, files in seeds.items():
    d = os.path.join(HERE, target)
    os.makedirs(d, exist_ok=True)
    for name, data in files:
        with open(os.path.join(d, name), "wb") as f:
            f.write(data)
print(sum(len(v) for v in seeds.values()), "seeds for", len(seeds), "targets")
