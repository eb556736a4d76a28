//! Side by side with VTK's `vtkFixedPointVolumeRayCastMapper` (`vtk_compare.py`, run from here so
//! one command times both renderers in the same run): same volume, image size, sample distance,
//! transfer function, shading and orbit.

use crate::measure::{self, Run, median, orbit};
use crate::report::{Table, ms, sig};
use crate::scenes::Source;
use std::path::{Path, PathBuf};
use std::process::Command;
use voxcast_core::{Image, Lighting, Pipeline, Preset, RenderSettings, VoxelData};
use voxcast_figures::png;

/// What VTK's script reported for one orbit.
#[derive(Debug)]
pub struct VtkRun {
    pub version: String,
    pub window: String,
    pub threads: u64,
    pub first_frame: f64,
    pub frames: Vec<f64>,
    pub mapper: Vec<f64>,
}

/// The comparison's outcome.
#[derive(Debug)]
pub struct Comparison {
    pub markdown: String,
    /// VTK's median frame time over ours (fused pipeline, all cores).
    pub ratio: f64,
    pub ours_frame: f64,
    pub vtk_frame: f64,
}

/// The script beside this crate's manifest.
#[must_use]
pub fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("vtk_compare.py")
}

/// Writes the volume as a headerless raw file for VTK when the source has none of its own.
fn raw_file(source: &Source) -> Result<(PathBuf, &'static str, bool), String> {
    if let Some((path, dtype)) = &source.raw {
        return Ok((path.clone(), dtype, false));
    }
    let path = std::env::temp_dir().join(format!("voxcast-perf-{}-{}.raw", source.key, std::process::id()));
    let (bytes, dtype): (Vec<u8>, _) = match source.volume.data() {
        VoxelData::U8(d) => (d.clone(), "u1"),
        VoxelData::U16(d) => (d.iter().flat_map(|v| v.to_le_bytes()).collect(), "<u2"),
        VoxelData::F32(d) => (d.iter().flat_map(|v| v.to_le_bytes()).collect(), "<f4"),
    };
    std::fs::write(&path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok((path, dtype, true))
}

/// Runs `vtk_compare.py` once.
fn run_vtk(
    source: &Source,
    preset: Preset,
    raw: &(PathBuf, &str),
    size: u32,
    step: f32,
    frames: usize,
    png: &Path,
) -> Result<VtkRun, String> {
    let volume = &source.volume;
    let tf = preset.transfer_function();
    let tf_json = serde_json::json!({
        "colour": tf.colour.iter().map(|c| [c.x, c.rgb[0], c.rgb[1], c.rgb[2]]).collect::<Vec<_>>(),
        "opacity": tf.opacity.iter().map(|o| [o.x, o.alpha]).collect::<Vec<_>>(),
    });
    let m = Lighting::default().material;
    let (lo, hi) = volume.value_range();
    let [x, y, z] = volume.dims();
    let sp = volume.spacing();
    let mut cmd = Command::new("python3");
    cmd.arg(script())
        .arg("--raw")
        .arg(&raw.0)
        .args(["--dtype", raw.1])
        .args(["--dims", &x.to_string(), &y.to_string(), &z.to_string()])
        .args(["--spacing", &sp.x.to_string(), &sp.y.to_string(), &sp.z.to_string()])
        .args(["--size", &size.to_string(), "--step", &step.to_string(), "--frames", &frames.to_string()])
        .args(["--azimuth0", "30", "--elevation", "20"])
        .args(["--tf", &tf_json.to_string(), "--range", &lo.to_string(), &hi.to_string()])
        .args(["--material", &m.ambient.to_string(), &m.diffuse.to_string(), &m.specular.to_string()])
        .arg(m.shininess.to_string())
        .arg("--out")
        .arg(png);
    let out = cmd.output().map_err(|e| format!("could not start python3: {e}"))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!(
            "vtk_compare.py failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).lines().rev().take(6).collect::<Vec<_>>().join(" / ")
        ));
    }
    let v: serde_json::Value = stdout
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .ok_or_else(|| format!("vtk_compare.py printed no JSON: {stdout}"))?;
    let floats =
        |f: &str| v[f].as_array().map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect()).unwrap_or_default();
    Ok(VtkRun {
        version: v["vtk_version"].as_str().unwrap_or("?").to_owned(),
        window: v["render_window"].as_str().unwrap_or("?").to_owned(),
        threads: v["threads"].as_u64().unwrap_or(0),
        first_frame: v["first_frame_seconds"].as_f64().unwrap_or(0.0),
        frames: floats("frame_seconds"),
        mapper: floats("mapper_seconds"),
    })
}

/// How the two images compare.
#[derive(Clone, Copy, Debug)]
struct Pixels {
    mean_diff: f64,
    max_diff: u8,
    /// Mean channel value over pixels where either image is not black.
    ours_brightness: f64,
    vtk_brightness: f64,
}

/// Ours | VTK | 4x their absolute difference, side by side.
fn side_by_side(ours: &Image, vtk_png: &Path, out: &Path) -> Result<Pixels, String> {
    let (tw, th, theirs) = png::read_rgba(vtk_png).map_err(|e| e.to_string())?;
    let (w, h) = (ours.width, ours.height);
    if (tw, th) != (w, h) {
        return Err(format!("VTK's image is {tw}x{th}, ours {w}x{h}"));
    }
    let mut canvas = vec![0u8; (3 * w * h * 4) as usize];
    let mut put = |x: u32, y: u32, p: [u8; 3]| {
        let at = 4 * (y * 3 * w + x) as usize;
        canvas[at..at + 4].copy_from_slice(&[p[0], p[1], p[2], 255]);
    };
    let (mut sum, mut max) = (0u64, 0u8);
    // Mean brightness of each image over the pixels where either shows the volume.
    let (mut ours_sum, mut theirs_sum, mut covered) = (0u64, 0u64, 0u64);
    for y in 0..h {
        for x in 0..w {
            let a = ours.pixel(x, y);
            let b = &theirs[4 * (y * w + x) as usize..][..4];
            let d: [u8; 3] = std::array::from_fn(|c| a[c].abs_diff(b[c]));
            for v in d {
                sum += u64::from(v);
                max = max.max(v);
            }
            if a[..3].iter().chain(&b[..3]).any(|&c| c > 0) {
                ours_sum += a[..3].iter().map(|&c| u64::from(c)).sum::<u64>();
                theirs_sum += b[..3].iter().map(|&c| u64::from(c)).sum::<u64>();
                covered += 3;
            }
            let [dr, dg, db] = d.map(|v| v.saturating_mul(4));
            put(x, y, [a[0], a[1], a[2]]);
            put(w + x, y, [b[0], b[1], b[2]]);
            put(2 * w + x, y, [dr, dg, db]);
        }
    }
    png::write(out, &canvas, 3 * w, h, png::ColorType::Rgba).map_err(|e| e.to_string())?;
    let covered = covered.max(1) as f64;
    Ok(Pixels {
        mean_diff: sum as f64 / (3.0 * f64::from(w) * f64::from(h)),
        max_diff: max,
        ours_brightness: ours_sum as f64 / covered,
        vtk_brightness: theirs_sum as f64 / covered,
    })
}

/// Times ours and VTK's over the same orbit, `rounds` times alternately, and writes the
/// side-by-side image to `out_dir/vtk-side-by-side.png`.
///
/// # Errors
/// When VTK cannot run here, with what was tried.
pub fn compare(
    source: &Source,
    preset: Preset,
    size: u32,
    step: f32,
    frames: usize,
    rounds: usize,
    out_dir: &Path,
) -> Result<Comparison, String> {
    let raw = raw_file(source)?;
    let tf = preset.transfer_function();
    let cams = orbit(frames);
    let fused = RenderSettings {
        width: size,
        height: size,
        step,
        pipeline: Pipeline::Fused,
        reconstruction: voxcast_core::Reconstruction::TrilinearEq6,
        ..RenderSettings::default()
    };
    let levoy = RenderSettings { pipeline: Pipeline::Levoy, ..fused };
    let vtk_png = std::env::temp_dir().join(format!("voxcast-perf-vtk-{}.png", std::process::id()));
    let mut ours: Vec<Run> = Vec::new();
    let mut ours_levoy: Vec<Run> = Vec::new();
    let mut theirs: Vec<VtkRun> = Vec::new();
    let result = (|| {
        for round in 0..rounds {
            eprintln!("  vtk round {}/{rounds}: voxcast", round + 1);
            ours.push(measure::run(&source.volume, &tf, &fused, &cams));
            ours_levoy.push(measure::run(&source.volume, &tf, &levoy, &cams));
            eprintln!("  vtk round {}/{rounds}: VTK", round + 1);
            theirs.push(run_vtk(source, preset, &(raw.0.clone(), raw.1), size, step, frames, &vtk_png)?);
        }
        Ok::<_, String>(())
    })();
    if raw.2 {
        let _ = std::fs::remove_file(&raw.0);
    }
    result?;
    // The report's image is of ct-skin; the other transfer functions get their own file.
    let image_name = if preset == Preset::CtSkin {
        "vtk-side-by-side.png".to_owned()
    } else {
        format!("vtk-side-by-side-{}.png", preset.name())
    };
    let image_path = out_dir.join(&image_name);
    let px = side_by_side(&ours[0].first, &vtk_png, &image_path)?;
    let _ = std::fs::remove_file(&vtk_png);

    let all = |runs: &[Run], f: fn(&measure::FrameTime) -> f64| {
        median(runs.iter().flat_map(|r| r.frames.iter().map(f)).collect())
    };
    let ours_frame = all(&ours, |f| f.frame);
    let ours_cast = all(&ours, |f| f.cast);
    let levoy_frame = all(&ours_levoy, |f| f.frame);
    let levoy_t1 = all(&ours_levoy, |f| f.frame + f.t1);
    let vtk_frame = median(theirs.iter().flat_map(|r| r.frames.iter().copied()).collect());
    let vtk_mapper = median(theirs.iter().flat_map(|r| r.mapper.iter().copied()).collect());
    let vtk_first = median(theirs.iter().map(|r| r.first_frame).collect());
    let v = &theirs[0];

    let mut t = Table::new(&["renderer", "median frame ms", "fps", "first frame ms", "VTK frame / this frame"]);
    let ratio = |x: f64| format!("{}x", sig(vtk_frame / x));
    t.row(vec![
        "voxcast fused (all cores)".into(),
        ms(ours_frame),
        sig(1.0 / ours_frame),
        "-".into(),
        ratio(ours_frame),
    ]);
    t.row(vec![
        "voxcast fused, ray casting only".into(),
        ms(ours_cast),
        sig(1.0 / ours_cast),
        "-".into(),
        ratio(ours_cast),
    ]);
    t.row(vec![
        "voxcast Levoy, cached RGBO".into(),
        ms(levoy_frame),
        sig(1.0 / levoy_frame),
        "-".into(),
        ratio(levoy_frame),
    ]);
    t.row(vec!["voxcast Levoy, T1 every view".into(), ms(levoy_t1), sig(1.0 / levoy_t1), "-".into(), ratio(levoy_t1)]);
    t.row(vec![
        format!("VTK {} vtkFixedPointVolumeRayCastMapper, Render()", v.version),
        ms(vtk_frame),
        sig(1.0 / vtk_frame),
        ms(vtk_first),
        "1x".into(),
    ]);
    t.row(vec![
        "VTK mapper's own TimeToDraw".into(),
        ms(vtk_mapper),
        sig(1.0 / vtk_mapper),
        "-".into(),
        format!("{}x", sig(vtk_frame / vtk_mapper)),
    ]);

    let s = source.volume.spacing();
    let markdown = format!(
        "{label}, {size}x{size}, step {step} voxel (VTK sample distance {sd} world units), `{preset}` \
         (VTK: the same control points denormalised over {range:?}, scalar opacity unit distance {unit}), \
         shading on (ambient/diffuse/specular/power 0.25/0.7/0.3/24, headlight), perspective 30 degrees, \
         the same {frames}-azimuth orbit; {rounds} rounds run alternately (voxcast, then VTK, per round), \
         medians over all frames of all rounds. VTK: {window}, {threads} threads (its default), \
         automatic sample-distance adjustment off, image sample distance 1; its first frame \
         (gradient and normal tables built) is excluded from its median, as our warm-up frame is.\n\n\
         {table}\n**Ratio: VTK's frame takes {r}x ours** (fused, all cores; {rm}x against VTK's mapper time alone).\n\n\
         ![voxcast fused | VTK fixed-point | 4x absolute difference]({image_name})\n\n\
         Left: voxcast (fused), middle: VTK, right: 4x the absolute difference (mean {mean_diff:.1}, \
         max {max_diff} of 255 per channel). Both are the first view of the orbit (azimuth 30, elevation 20). \
         The geometry (camera, silhouette, sampling) matches; the shading does not quite: over the pixels \
         where either image shows the volume, the mean channel value is {ob:.1} for voxcast and {vb:.1} for \
         VTK, whose fixed-point mapper shades per voxel from precomputed, quantised normals through its own \
         lighting tables, so most of the difference panel is brightness, not shape.\n",
        label = source.label,
        preset = preset.name(),
        sd = step * source.volume.min_spacing(),
        range = source.volume.value_range(),
        unit = s.min_element(),
        window = v.window,
        threads = v.threads,
        table = t.markdown(),
        r = sig(vtk_frame / ours_frame),
        rm = sig(vtk_mapper / ours_frame),
        mean_diff = px.mean_diff,
        max_diff = px.max_diff,
        ob = px.ours_brightness,
        vb = px.vtk_brightness,
    );
    Ok(Comparison { markdown, ratio: vtk_frame / ours_frame, ours_frame, vtk_frame })
}
