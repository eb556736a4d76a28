//! `quality=auto`'s probed choices (`voxcast_core::quality_probe`), kept per volume identity,
//! transfer function, view bucket, probe frame, settings and budget: probing renders a few small
//! frames, and every camera of a view bucket gets the same choice, so orbiting within a bucket,
//! idle refinement and the other bands of a frame reuse it. The server keeps [`CAPACITY`] for
//! all its volumes, a viewer's session a few for its volume.

use crate::mru::Mru;
use voxcast_core::quality::SceneFeatures;
use voxcast_core::quality_probe::{self, Probed, probe_settings, view_bucket};
use voxcast_core::{OrbitCamera, Reconstruction, RenderError, RenderSettings, TransferFunction, Volume};

/// Entries a server keeps.
pub const CAPACITY: usize = 256;

/// The choices by [`key`]; the least recently used goes first.
#[derive(Debug)]
pub struct ProbeCache(Mru<String, Probed>);

impl Default for ProbeCache {
    fn default() -> Self {
        Self::with_capacity(CAPACITY)
    }
}

/// Everything the choice depends on, as text: what is not part of it (the step and
/// reconstruction it chooses, the frame's size beyond the probe's, the paths that give the same
/// bits) is set to one value first.
fn key(volume: u128, tf: &TransferFunction, camera: &OrbitCamera, settings: &RenderSettings, budget_db: f32) -> String {
    let s = RenderSettings {
        step: 1.0,
        reconstruction: Reconstruction::default(),
        simd: true,
        simd_path: None,
        parallel: false,
        ..probe_settings(settings)
    };
    format!(
        "{volume:032x} {} {:?} {s:?} {}",
        serde_json::to_string(tf).unwrap_or_default(),
        view_bucket(camera),
        budget_db.to_bits()
    )
}

impl ProbeCache {
    /// A cache of at most `capacity` entries (at least one).
    #[must_use]
    pub fn with_capacity(capacity: usize) -> Self {
        Self(Mru::with_capacity(capacity))
    }

    /// The probed choice for a frame of `settings` of `volume` (identity `hash`) under `tf` seen
    /// by `camera`, and whether it was cached. Probing runs outside the lock.
    ///
    /// # Errors
    /// What the core's checks of the settings give.
    #[allow(clippy::too_many_arguments)]
    pub fn get_or_probe(
        &self,
        hash: u128,
        volume: &Volume,
        tf: &TransferFunction,
        camera: &OrbitCamera,
        settings: &RenderSettings,
        features: &SceneFeatures,
        budget_db: f32,
    ) -> Result<(Probed, bool), RenderError> {
        let key = key(hash, tf, camera, settings, budget_db);
        if let Some(found) = self.0.get(&key) {
            return Ok((found, true));
        }
        let probed = quality_probe::choose_by_probe(volume, tf, camera, settings, features, budget_db)?;
        self.0.insert(key, probed);
        Ok((probed, false))
    }

    /// Entries held.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::Preset;
    use voxcast_core::procedural::head_phantom;

    #[test]
    fn a_view_bucket_shares_one_choice_and_anything_else_probes_again() {
        let cache = ProbeCache::with_capacity(8);
        let volume = head_phantom([24, 24, 12]);
        let tf = Preset::CtSkin.transfer_function();
        let f = SceneFeatures::measure(&volume, &tf);
        let cam = OrbitCamera::default();
        let s = RenderSettings { width: 96, height: 64, ..RenderSettings::default() };
        let (first, cached) = cache.get_or_probe(1, &volume, &tf, &cam, &s, &f, 30.0).unwrap();
        assert!(!cached);
        let near = OrbitCamera { azimuth_deg: cam.azimuth_deg + 3.0, ..cam };
        let bigger = RenderSettings { width: 960, height: 640, step: 0.25, ..s };
        assert_eq!(cache.get_or_probe(1, &volume, &tf, &near, &bigger, &f, 30.0).unwrap(), (first, true));
        // Uncached, the same camera bucket gives the same choice.
        let fresh = quality_probe::choose_by_probe(&volume, &tf, &near, &bigger, &f, 30.0).unwrap();
        assert_eq!(fresh, first);
        let far = OrbitCamera { azimuth_deg: cam.azimuth_deg + 40.0, ..cam };
        assert!(!cache.get_or_probe(1, &volume, &tf, &far, &s, &f, 30.0).unwrap().1, "another view");
        assert!(!cache.get_or_probe(1, &volume, &tf, &cam, &s, &f, 35.0).unwrap().1, "another budget");
        assert!(!cache.get_or_probe(2, &volume, &tf, &cam, &s, &f, 30.0).unwrap().1, "another volume");
        let lit = RenderSettings { jitter: !s.jitter, ..s };
        assert!(!cache.get_or_probe(1, &volume, &tf, &cam, &lit, &f, 30.0).unwrap().1, "other settings");
        let bone = Preset::CtBone.transfer_function();
        assert!(!cache.get_or_probe(1, &volume, &bone, &cam, &s, &f, 30.0).unwrap().1, "another transfer function");
        assert_eq!(cache.len(), 6);
        for hash in 10..20 {
            cache.get_or_probe(hash, &volume, &tf, &cam, &s, &f, 30.0).unwrap();
        }
        assert_eq!(cache.len(), 8);
        assert!(!cache.get_or_probe(1, &volume, &tf, &cam, &s, &f, 30.0).unwrap().1, "the oldest went first");
    }
}
