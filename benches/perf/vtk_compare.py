#!/usr/bin/env python3
"""VTK's side of voxcast's performance comparison (issue 7).

Renders a raw volume with vtkFixedPointVolumeRayCastMapper (VTK's multithreaded CPU ray caster,
its threads left at the default: one per core) offscreen, over the same orbit, image size, sample
distance, transfer function and shading as voxcast's `perf vtk`, and prints one JSON line of
timings. `perf vtk` (and the full `perf` run) starts this script itself, so one command runs both
renderers in the same run; it can also be run alone:

    python3 benches/perf/vtk_compare.py --raw ../shared/data/ct-head/CThead_256x256x113_uint16_be.raw \
        --dtype '>u2' --dims 256 256 113 --spacing 1 1 2 --frames 12 --out /tmp/vtk.png

Matching voxcast's conventions:
- World frame: voxel (i, j, k) sits at ((i, j, k) - (n - 1) / 2) * spacing (the volume is centred on
  the origin), so the image data's origin is -(n - 1) / 2 * spacing.
- Camera (voxcast's OrbitCamera): azimuth about +z from +x, elevation towards +z, perspective with a
  30 degree vertical field of view, looking at the origin from distance 1.1 R / sin(15 deg) / zoom,
  R the half-diagonal of the box dims * spacing; view up +z.
- Step: voxcast's step is in voxels of the smallest spacing; VTK's sample distance is in world
  units, so it is step * min(spacing). Automatic sample-distance adjustment is off.
- Transfer function: voxcast's control points are normalised over the volume's value range and its
  opacities are per step of one smallest-spacing voxel; VTK's scalar opacity unit distance is set
  to that voxel, so both correct opacity for the step the same way.
- Shading: VTK's default headlight, ambient / diffuse / specular / power as given.
"""

import argparse
import json
import math
import os
import sys
import time

# Render offscreen through EGL without trying an X display first (there is none here).
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np  # noqa: E402
import vtk  # noqa: E402
from vtk.util import numpy_support  # noqa: E402


def orbit_eye(azimuth_deg, elevation_deg, zoom, dims, spacing, fov_y_deg=30.0):
    """voxcast's OrbitCamera eye position (target at the origin)."""
    half = [0.5 * n * s for n, s in zip(dims, spacing)]
    radius = math.sqrt(sum(h * h for h in half))
    distance = 1.1 * radius / math.sin(math.radians(fov_y_deg) / 2.0) / zoom
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    offset = (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))
    return [distance * c for c in offset]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--raw", required=True, help="headerless voxels, x fastest")
    ap.add_argument("--dtype", default=">u2", help="numpy dtype of the raw file (default big-endian uint16)")
    ap.add_argument("--dims", type=int, nargs=3, default=[256, 256, 113])
    ap.add_argument("--spacing", type=float, nargs=3, default=[1.0, 1.0, 2.0])
    ap.add_argument("--size", type=int, default=512, help="image width and height")
    ap.add_argument("--step", type=float, default=0.5, help="voxcast step: voxels of the smallest spacing")
    ap.add_argument("--frames", type=int, default=12, help="azimuths of the orbit")
    ap.add_argument("--azimuth0", type=float, default=30.0)
    ap.add_argument("--elevation", type=float, default=20.0)
    ap.add_argument("--zoom", type=float, default=1.0)
    ap.add_argument(
        "--tf",
        help='transfer function as JSON {"colour": [[x, r, g, b], ...], "opacity": [[x, a], ...]}, '
        "x normalised over the value range (default: voxcast's Preset::CtSkin)",
    )
    ap.add_argument("--range", type=float, nargs=2, help="value range the tf is normalised over (default: data min, max)")
    ap.add_argument("--material", type=float, nargs=4, default=[0.25, 0.7, 0.3, 24.0], help="ambient diffuse specular power")
    ap.add_argument("--out", help="PNG of the first view of the orbit")
    args = ap.parse_args()

    # Load: numpy straight from the raw file, handed to VTK without a reader.
    t_load = time.perf_counter()
    nx, ny, nz = args.dims
    data = np.fromfile(args.raw, dtype=np.dtype(args.dtype), count=nx * ny * nz)
    if data.size != nx * ny * nz:
        sys.exit(f"{args.raw}: {data.size} voxels, expected {nx * ny * nz}")
    native = data.astype(data.dtype.newbyteorder("="), copy=False)
    image = vtk.vtkImageData()
    image.SetDimensions(nx, ny, nz)
    image.SetSpacing(*args.spacing)
    image.SetOrigin(*[-(n - 1) / 2.0 * s for n, s in zip(args.dims, args.spacing)])
    scalars = numpy_support.numpy_to_vtk(native, deep=True)
    scalars.SetName("values")
    image.GetPointData().SetScalars(scalars)
    load_seconds = time.perf_counter() - t_load
    lo, hi = args.range if args.range else (float(native.min()), float(native.max()))

    # Transfer function (voxcast's Preset::CtSkin by default), denormalised to data values.
    tf = json.loads(args.tf) if args.tf else {
        "colour": [[0.0, 0.0, 0.0, 0.0], [0.2, 0.9, 0.65, 0.55], [1.0, 1.0, 0.9, 0.8]],
        "opacity": [[0.0, 0.0], [0.18, 0.0], [0.24, 0.7], [1.0, 0.7]],
    }
    colour = vtk.vtkColorTransferFunction()
    for x, r, g, b in tf["colour"]:
        colour.AddRGBPoint(lo + x * (hi - lo), r, g, b)
    opacity = vtk.vtkPiecewiseFunction()
    for x, a in tf["opacity"]:
        opacity.AddPoint(lo + x * (hi - lo), a)

    ambient, diffuse, specular, power = args.material
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(colour)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(min(args.spacing))
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOn()
    prop.SetAmbient(ambient)
    prop.SetDiffuse(diffuse)
    prop.SetSpecular(specular)
    prop.SetSpecularPower(power)

    mapper = vtk.vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputData(image)
    mapper.SetAutoAdjustSampleDistances(0)
    mapper.SetLockSampleDistanceToInputSpacing(0)
    sample_distance = args.step * min(args.spacing)
    mapper.SetSampleDistance(sample_distance)
    mapper.SetInteractiveSampleDistance(sample_distance)
    mapper.SetImageSampleDistance(1.0)
    mapper.SetMinimumImageSampleDistance(1.0)
    mapper.SetMaximumImageSampleDistance(1.0)

    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    renderer = vtk.vtkRenderer()
    renderer.SetBackground(0.0, 0.0, 0.0)
    renderer.AddVolume(volume)
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(args.size, args.size)
    window.AddRenderer(renderer)

    camera = renderer.GetActiveCamera()
    camera.SetViewAngle(30.0)
    camera.SetFocalPoint(0.0, 0.0, 0.0)
    camera.SetViewUp(0.0, 0.0, 1.0)

    def look(azimuth):
        camera.SetPosition(*orbit_eye(azimuth, args.elevation, args.zoom, args.dims, args.spacing))
        camera.SetFocalPoint(0.0, 0.0, 0.0)
        camera.SetViewUp(0.0, 0.0, 1.0)
        renderer.ResetCameraClippingRange()

    azimuths = [args.azimuth0 + 360.0 * i / args.frames for i in range(args.frames)]

    # First frame: VTK builds its gradient and normal tables here (its counterpart of T1).
    look(azimuths[0])
    t0 = time.perf_counter()
    window.Render()
    first_seconds = time.perf_counter() - t0

    frame_seconds, mapper_seconds = [], []
    for az in azimuths:
        look(az)
        t0 = time.perf_counter()
        window.Render()
        frame_seconds.append(time.perf_counter() - t0)
        mapper_seconds.append(mapper.GetTimeToDraw())

    if args.out:
        look(azimuths[0])
        window.Render()
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(window)
        grab.ReadFrontBufferOff()
        grab.Update()
        writer = vtk.vtkPNGWriter()
        writer.SetFileName(args.out)
        writer.SetInputConnection(grab.GetOutputPort())
        writer.Write()

    print(
        json.dumps(
            {
                "vtk_version": vtk.vtkVersion.GetVTKVersion(),
                "render_window": window.GetClassName(),
                "threads": mapper.GetNumberOfThreads(),
                "sample_distance": sample_distance,
                "value_range": [lo, hi],
                "load_seconds": load_seconds,
                "first_frame_seconds": first_seconds,
                "frame_seconds": frame_seconds,
                "mapper_seconds": mapper_seconds,
                "azimuths": azimuths,
                "image": args.out,
            }
        )
    )


if __name__ == "__main__":
    main()
