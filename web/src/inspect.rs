//! What the page asks about the volume on its main thread, besides rendering: the per-volume
//! defaults and presets (the core's `defaults` and `presets`, as the server lists them), slices
//! through a window/level (the core's `render_slice`, as `GET /api/slice` serves them), the value
//! under the cursor, and where a slice plane lies in the 3D view.

use crate::params::ViewFrame;
use serde::Serialize;
use voxcast_core::defaults::VolumeDefaults;
use voxcast_core::histogram::Histogram;
use voxcast_core::presets::NamedPreset;
use voxcast_core::screen::screen_from_world;
use voxcast_core::slice::{
    Convention, SliceAt, SliceAxis, anatomical_plane, distance_mm, render_slice, roi_stats, slice_count, slice_labels,
    slice_layout, voxel_at,
};
use voxcast_core::window::Window;
use voxcast_core::{Modality, TransferFunction, Volume};
use voxcast_formats::label_names::LabelName;

/// A modality from its API name (`ct`, `mr`, `label`, `other`).
#[must_use]
pub fn modality_from_name(name: &str) -> Option<Modality> {
    [Modality::Ct, Modality::Mr, Modality::Label, Modality::Other].into_iter().find(|m| m.name() == name)
}

/// A preset placed for this volume, as the page's menu lists it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlacedPreset {
    pub name: &'static str,
    pub placement: &'static str,
    pub tf: TransferFunction,
}

/// A window preset resolved for this volume.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlacedWindow {
    pub name: &'static str,
    pub width: f32,
    pub level: f32,
}

/// The defaults as the page applies them (the server's `defaults` object, with the presets'
/// transfer functions placed).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PageDefaults {
    pub modality: &'static str,
    pub modality_source: &'static str,
    pub hounsfield: bool,
    pub preset: &'static str,
    /// The pipeline the volume renders by: `levoy` for a label map, else `fused`
    /// (`voxcast_core::defaults`).
    pub pipeline: &'static str,
    pub window: PlacedWindow,
    pub zoom: f32,
    pub presets: Vec<PlacedPreset>,
    pub windows: Vec<PlacedWindow>,
    /// Names of the slices across `i`, `j`, `k`: anatomical for axis-aligned orientations.
    pub slice_planes: [&'static str; 3],
    /// The patient directions at the edges of the slices across `i`, `j`, `k` in each display
    /// convention (`radiological`, `neurological`): `[left, right, top, bottom]` each
    /// (`voxcast_core::slice::slice_labels`, what `GET /api/slice` sends).
    pub slice_labels: std::collections::BTreeMap<&'static str, [[String; 4]; 3]>,
    /// The unit of values shown to the user (`HU` for CT in HU, else empty).
    pub units: &'static str,
    pub notes: Vec<String>,
}

/// The page's defaults for `volume` (histogram `h`, the file's stated modality, and a preset the
/// source insists on, such as the embedded phantom's own).
#[must_use]
pub fn page_defaults(
    volume: &Volume,
    h: &Histogram,
    stated: Option<Modality>,
    preset_override: Option<NamedPreset>,
) -> PageDefaults {
    page_defaults_named(volume, h, stated, preset_override, &[])
}

/// [`page_defaults`] for a volume that came with a label list: the `labels` preset takes the
/// list's colours where it gives them ([`label_table`]).
#[must_use]
pub fn page_defaults_named(
    volume: &Volume,
    h: &Histogram,
    stated: Option<Modality>,
    preset_override: Option<NamedPreset>,
    names: &[LabelName],
) -> PageDefaults {
    let d = VolumeDefaults::decide(volume, h, stated);
    let preset = preset_override.unwrap_or(d.preset);
    let mut presets: Vec<PlacedPreset> = d
        .offered_presets(h)
        .into_iter()
        .filter_map(|p| {
            let tf = if p == NamedPreset::Labels {
                label_table(h, names, &[]).ok()?
            } else {
                p.transfer_function(h, d.hounsfield).ok()?
            };
            Some(PlacedPreset { name: p.name(), placement: p.placement(), tf })
        })
        .collect();
    if !presets.iter().any(|p| p.name == preset.name()) {
        if let Ok(tf) = preset.transfer_function(h, d.hounsfield) {
            presets.insert(0, PlacedPreset { name: preset.name(), placement: preset.placement(), tf });
        }
    }
    let windows = d
        .offered_windows()
        .into_iter()
        .filter_map(|w| {
            let win = w.window(h, d.hounsfield).ok()?;
            Some(PlacedWindow { name: w.name(), width: win.width, level: win.level })
        })
        .collect();
    let orientation = volume.orientation();
    let planes = SliceAxis::ALL.map(|a| anatomical_plane(orientation, a));
    let slice_planes = match planes {
        [Some(a), Some(b), Some(c)] => [a, b, c],
        _ => SliceAxis::ALL.map(SliceAxis::name),
    };
    PageDefaults {
        modality: d.modality.name(),
        modality_source: d.modality_source.name(),
        hounsfield: d.hounsfield,
        preset: preset.name(),
        pipeline: VolumeDefaults::pipeline_for(preset).name(),
        window: PlacedWindow { name: d.window_preset.name(), width: d.window.width, level: d.window.level },
        zoom: d.zoom,
        presets,
        windows,
        slice_planes,
        slice_labels: Convention::ALL
            .into_iter()
            .map(|c| (c.name(), SliceAxis::ALL.map(|a| slice_labels(orientation, a, c))))
            .collect(),
        units: if d.hounsfield { "HU" } else { "" },
        notes: d.notes,
    }
}

/// One label of a label map, as the page lists it: its value, voxel count, name (from a label
/// list, else empty), colour and whether the transfer function shows it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LabelRow {
    pub value: f32,
    pub voxels: u64,
    pub name: String,
    pub rgb: [f32; 3],
    pub shown: bool,
}

/// The `labels` colour table with the list's colours (`names`) and the labels `hidden`
/// transparent ([`voxcast_core::presets::label_table_with`]).
///
/// # Errors
/// When the volume is not a label map.
pub fn label_table(h: &Histogram, names: &[LabelName], hidden: &[f32]) -> Result<TransferFunction, String> {
    let colour = |v: f32| {
        names.iter().find(|n| n.value as f32 == v).and_then(|n| n.rgb).map(|c| c.map(|b| f32::from(b) / 255.0))
    };
    voxcast_core::presets::label_table_with(h, &colour, hidden).map_err(|e| e.to_string())
}

/// The labels of the map `h` (none for a volume that is not one), under `tf`: a label is shown
/// when `tf` gives its value any opacity, and has the colour `tf` gives it.
#[must_use]
pub fn label_rows(h: &Histogram, names: &[LabelName], tf: &TransferFunction) -> Vec<LabelRow> {
    let Ok(labels) = voxcast_core::presets::labels_of(h) else { return Vec::new() };
    let (lo, hi) = h.range();
    let x = |v: f32| if hi > lo { ((v - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.0 };
    labels
        .into_iter()
        .map(|(value, voxels)| LabelRow {
            value,
            voxels,
            name: names.iter().find(|n| n.value as f32 == value).map(|n| n.name.clone()).unwrap_or_default(),
            rgb: tf.colour_at(x(value)).to_array(),
            shown: tf.opacity_at(x(value)) > 0.0,
        })
        .collect()
}

fn axis(name: &str) -> Result<SliceAxis, String> {
    SliceAxis::from_name(name).ok_or_else(|| format!("axis {name:?}: expected i, j or k"))
}

fn convention(name: &str) -> Result<Convention, String> {
    Convention::from_name(name).ok_or_else(|| format!("convention {name:?}: expected radiological or neurological"))
}

/// Slice `index` across `axis` through the window `(width, level)`, laid out for the display
/// convention named `convention`: `(image width, height, grey bytes)`.
pub fn slice(
    volume: &Volume,
    axis_name: &str,
    index: u32,
    width: f32,
    level: f32,
    convention_name: &str,
) -> Result<(usize, usize, Vec<u8>), String> {
    let (a, c) = (axis(axis_name)?, convention(convention_name)?);
    let window = Window::new(width, level).map_err(|e| e.to_string())?;
    let img = render_slice(volume, a, index as usize, window, c).map_err(|e| e.to_string())?;
    Ok((img.width, img.height, img.grey))
}

/// `[image width, image height, slice count, voxel axis of the columns, voxel axis of the rows]`
/// of slices across `axis` laid out for `convention` (the page scales each by its spacing).
pub fn slice_shape(volume: &Volume, axis_name: &str, convention_name: &str) -> Result<[usize; 5], String> {
    let a = axis(axis_name)?;
    let layout = slice_layout(volume.orientation(), a, convention(convention_name)?);
    let (width, height) = layout.size(volume.dims());
    Ok([width, height, slice_count(volume, a), layout.columns, layout.rows])
}

/// The voxel at pixel `(column, row)` of a slice and its value: `[i, j, k, value]`, or `None`
/// outside.
pub fn value_at(
    volume: &Volume,
    axis_name: &str,
    convention_name: &str,
    index: u32,
    column: u32,
    row: u32,
) -> Result<Option<[f64; 4]>, String> {
    let (a, c) = (axis(axis_name)?, convention(convention_name)?);
    Ok(voxel_at(volume, a, c, index as usize, column as usize, row as usize)
        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64, f64::from(volume.voxel(p[0], p[1], p[2]))]))
}

/// A measurement on slice `index` across `axis` (laid out for `convention`) between the slice
/// points `a` and `b` (`[column, row]`, fractional pixels): `kind` `distance` gives `[mm]`,
/// `circle` (about `a`, through `b`) gives `[count, mean, sd, min, max]` of the voxels inside, in
/// the volume's units.
pub fn measure(
    volume: &Volume,
    kind: &str,
    axis_name: &str,
    convention_name: &str,
    index: u32,
    a: [f64; 2],
    b: [f64; 2],
) -> Result<Vec<f64>, String> {
    let (ax, c) = (axis(axis_name)?, convention(convention_name)?);
    if [a, b].iter().flatten().any(|x| !x.is_finite()) {
        return Err(format!("measure: points must be finite, not {a:?} and {b:?}"));
    }
    let index = index as usize;
    if index >= slice_count(volume, ax) {
        return Err(format!("measure: slice {index} is past the {} across {}", slice_count(volume, ax), ax.name()));
    }
    let slice = SliceAt { axis: ax, index, convention: c };
    match kind {
        "distance" => Ok(vec![distance_mm(volume, slice, a, b)]),
        "circle" => {
            let s = roi_stats(volume, slice, a, b).map_err(|e| e.to_string())?;
            Ok(vec![s.count as f64, s.mean, s.sd, f64::from(s.min), f64::from(s.max)])
        }
        other => Err(format!("measure {other:?}: expected distance or circle")),
    }
}

/// The image positions (pixels of the frame `params` describes) of the four corners of
/// slice `index` across `axis` (the plane through the voxel centres, spanning the domain box),
/// in order around the quad; `None` when a corner is behind the eye.
pub fn slice_outline(
    volume: &Volume,
    params: &ViewFrame,
    axis_name: &str,
    index: u32,
) -> Result<Option<[[f32; 2]; 4]>, String> {
    let a = axis(axis_name)?;
    let s = &params.request.settings;
    let radius = volume.world_half_extent().length();
    let view = params.request.camera.view(radius, s.width, s.height).map_err(|e| e.to_string())?;
    let (lo, hi) = volume.voxel_box();
    let (u, v) = a.others();
    let mut out = [[0.0; 2]; 4];
    for (n, (su, sv)) in [(false, false), (true, false), (true, true), (false, true)].into_iter().enumerate() {
        let mut p = glam::Vec3::ZERO;
        p[a.index()] = index as f32;
        p[u] = if su { hi[u] } else { lo[u] };
        p[v] = if sv { hi[v] } else { lo[v] };
        let Some(xy) = screen_from_world(&view, volume.world_from_voxel(p)) else { return Ok(None) };
        out[n] = xy;
    }
    Ok(Some(out))
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::procedural::head_phantom;

    #[test]
    fn the_page_gets_the_servers_defaults_and_placed_presets() {
        let v = head_phantom([24, 24, 12]);
        let h = Histogram::of(&v);
        let d = page_defaults(&v, &h, None, None);
        let core = VolumeDefaults::decide(&v, &h, None);
        assert_eq!((d.preset, d.zoom, d.modality), (core.preset.name(), core.zoom, core.modality.name()));
        assert_eq!(d.slice_planes, ["sagittal", "coronal", "axial"]);
        assert_eq!(d.slice_labels["radiological"][2], ["R", "L", "A", "P"].map(String::from), "axial, radiological");
        assert_eq!(d.slice_labels["neurological"][2], ["L", "R", "A", "P"].map(String::from), "axial, neurological");
        assert_eq!(d.slice_labels.len(), 2);
        assert!(d.presets.iter().all(|p| p.tf.validate().is_ok()));
        let forced =
            page_defaults(&v, &h, Some(Modality::Mr), Some(NamedPreset::Range(voxcast_core::Preset::HeadPhantom)));
        assert_eq!((forced.preset, forced.modality), ("head-phantom", "mr"));
        assert!(forced.presets.iter().any(|p| p.name == "head-phantom"));
    }

    #[test]
    fn slices_values_and_outlines() {
        let v = head_phantom([16, 12, 8]);
        let (w, h, grey) = slice(&v, "j", 3, 255.0, 127.5, "radiological").unwrap();
        assert_eq!((w, h, grey.len()), (16, 8, 128));
        assert_eq!(slice_shape(&v, "i", "radiological").unwrap(), [12, 8, 16, 1, 2]);
        let [i, j, k, value] = value_at(&v, "k", "radiological", 2, 5, 4).unwrap().unwrap();
        assert_eq!((i, j, k), (5.0, 4.0, 2.0));
        assert_eq!(value as f32, v.voxel(5, 4, 2));
        // Neurologically the axial slice is mirrored: column 5 shows i = 15 - 5.
        let [i, ..] = value_at(&v, "k", "neurological", 2, 5, 4).unwrap().unwrap();
        assert_eq!(i, 10.0);
        assert!(value_at(&v, "k", "radiological", 2, 16, 0).unwrap().is_none());
        assert!(slice(&v, "q", 0, 1.0, 0.0, "radiological").is_err());
        assert!(slice(&v, "k", 8, 1.0, 0.0, "radiological").is_err());
        let bad = slice(&v, "k", 0, 1.0, 0.0, "upside-down").unwrap_err();
        assert!(bad.contains("radiological or neurological"), "{bad}");
        // Measurements: 3 pixels along i at 1 mm; a circle of one voxel holds that voxel.
        assert_eq!(measure(&v, "distance", "k", "radiological", 2, [0.5, 0.5], [3.5, 0.5]).unwrap().len(), 1);
        let one = measure(&v, "circle", "k", "radiological", 2, [5.5, 4.5], [5.7, 4.5]).unwrap();
        assert_eq!(
            one,
            vec![1.0, f64::from(v.voxel(5, 4, 2)), 0.0, f64::from(v.voxel(5, 4, 2)), f64::from(v.voxel(5, 4, 2))]
        );
        assert!(
            measure(&v, "angle", "k", "radiological", 2, [0.0; 2], [1.0; 2])
                .unwrap_err()
                .contains("distance or circle")
        );
        assert!(measure(&v, "circle", "k", "radiological", 8, [0.0; 2], [1.0; 2]).is_err());
        assert!(measure(&v, "distance", "k", "radiological", 2, [f64::NAN, 0.0], [1.0; 2]).is_err());
        // The k plane through the middle, seen from above, covers the middle of the frame.
        let params = ViewFrame::from_json(r#"{"request": {"width": 100, "height": 100, "elevation": 89}}"#).unwrap();
        let quad = slice_outline(&v, &params, "k", 4).unwrap().unwrap();
        let centre = quad.iter().fold([0.0, 0.0], |c, p| [c[0] + p[0] / 4.0, c[1] + p[1] / 4.0]);
        assert!((centre[0] - 50.0).abs() < 2.0 && (centre[1] - 50.0).abs() < 2.0, "{quad:?}");
    }
}
