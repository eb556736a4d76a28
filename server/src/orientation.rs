//! Patient space in the API: the anatomical labels of a rendered view's edges
//! (`X-Orientation-Labels`) and the orientations given on the command line (`--orientation`).
//! What the volume listing says about an orientation is [`crate::entry::OrientationInfo`].
//!
//! The whole project renders in LPS patient space (mm): `+x` the patient's left, `+y` posterior,
//! `+z` superior (see `voxcast_core::Orientation`). The camera orbits there, so which patient
//! direction an image edge shows depends on the camera alone.

use crate::entry::VolumeEntry;
use voxcast_core::{Orientation, screen_labels};
use voxcast_request::RenderRequest;

/// `left=R right=L top=S bottom=I`: the patient directions at the image's edges for the render
/// `params` describe (empty when the camera is invalid, which validation has refused before).
#[must_use]
pub fn orientation_labels(params: &RenderRequest) -> String {
    let s = &params.settings;
    let Ok(view) = params.camera.view(1.0, s.width, s.height) else { return String::new() };
    let [left, right, top, bottom] = screen_labels(view.right, view.up);
    format!("left={left} right={right} top={top} bottom={bottom}")
}

/// `NAME=AXES` pairs of `serve --orientation`, checked.
pub fn parse_assumed(pairs: &[String]) -> anyhow::Result<Vec<(String, String)>> {
    pairs
        .iter()
        .map(|p| {
            let (name, axes) = p
                .split_once('=')
                .ok_or_else(|| anyhow::anyhow!("--orientation `{p}`: expected NAME=AXES, e.g. CThead=LPI"))?;
            check_axes(axes)?;
            Ok((name.to_owned(), axes.to_owned()))
        })
        .collect()
}

fn check_axes(axes: &str) -> anyhow::Result<Orientation> {
    Orientation::from_code(axes, [0.0; 3]).ok_or_else(|| {
        anyhow::anyhow!(
            "orientation `{axes}`: expected three letters, one of each pair L/R, P/A, S/I: the patient directions \
             voxel axes i, j, k point to (e.g. LPS, RAS, LPI)"
        )
    })
}

/// `entry` with its voxel axes pointing to `axes` (e.g. `LPI`), its origin kept, and a note.
pub fn assume(entry: VolumeEntry, axes: &str) -> anyhow::Result<VolumeEntry> {
    let given = check_axes(axes)?;
    let VolumeEntry { name, source, format, volume, mut notes, .. } = entry;
    let was = volume.orientation().code();
    let origin = volume.orientation().origin().to_array();
    let d = given.direction();
    let o = Orientation::new([d.x_axis.to_array(), d.y_axis.to_array(), d.z_axis.to_array()], origin)
        .map_err(|e| anyhow::anyhow!("orientation `{axes}`: {e}"))?;
    notes.push(format!("orientation given on the command line: voxel axes point {} (the file's: {was})", o.code()));
    Ok(VolumeEntry::new(name, source, format, volume.with_orientation(o), notes))
}
