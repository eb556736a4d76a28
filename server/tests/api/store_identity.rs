//! Stored volumes read back, and content identity cannot be forged (issue 27, items 1 and 2):
//! random orientations round-trip through a second store instance and a restart with the same
//! id and hash; volumes that differ in one voxel or one geometry field never share an id, an
//! ETag or a cache entry; a version 2 store is migrated on open.

use crate::common::{config, get};
use crate::store::TempDir;
use glam::{Mat3, Quat, Vec3};
use std::collections::HashSet;
use voxcast_core::{Modality, Orientation, Volume, VoxelData};
use voxcast_server::entry::{Source, VolumeEntry};
use voxcast_server::hash::hex;
use voxcast_server::store::{Store, StoredOrientation};
use voxcast_server::{AppState, app, store_v2};

/// xorshift64*: deterministic, no crate.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn rotation(&mut self) -> Mat3 {
        let q = Quat::from_xyzw(
            self.unit() as f32 - 0.5,
            self.unit() as f32 - 0.5,
            self.unit() as f32 - 0.5,
            self.unit() as f32 - 0.5,
        );
        Mat3::from_quat(q.normalize())
    }
}

/// Direction columns and origin of the `i`-th test orientation, as a reader would pass them to
/// `Orientation::new`: oblique rotations, near-axis ones, flipped (left-handed) ones, DICOM
/// Image Orientation (Patient) as 6-decimal strings with the slice direction their cross
/// product, and a reader that normalises in f64 first (formats' geometry).
fn columns(rng: &mut Rng, i: usize) -> [[f32; 3]; 3] {
    let cols = |m: Mat3| [m.x_axis.to_array(), m.y_axis.to_array(), m.z_axis.to_array()];
    match i % 5 {
        0 => cols(rng.rotation()),
        1 => {
            let e = 10f64.powf(-3.0 - 4.0 * rng.unit()) as f32;
            let tiny = Quat::from_axis_angle(Vec3::new(rng.unit() as f32, 1.0, rng.unit() as f32).normalize(), e);
            cols(Mat3::from_quat(tiny))
        }
        2 => {
            let mut c = cols(rng.rotation());
            let flip = (rng.next() % 3) as usize;
            c[flip] = c[flip].map(|v| -v);
            c
        }
        3 => {
            let r = rng.rotation();
            let six = |v: Vec3| v.to_array().map(|x| format!("{x:.6}").parse::<f64>().unwrap());
            let (row, col) = (six(r.x_axis), six(r.y_axis));
            let k = [
                row[1] * col[2] - row[2] * col[1],
                row[2] * col[0] - row[0] * col[2],
                row[0] * col[1] - row[1] * col[0],
            ];
            [row, col, k].map(|v| v.map(|x| x as f32))
        }
        _ => {
            let r = rng.rotation();
            [r.x_axis, r.y_axis, r.z_axis].map(|c| {
                let c = c.to_array().map(|x| f64::from(x) * (0.5 + 3.0 * rng.unit()));
                let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
                c.map(|x| (x / n) as f32)
            })
        }
    }
}

/// A 2x2x2 u16 volume of random voxels with orientation `i` (see [`columns`]).
fn oriented(rng: &mut Rng, i: usize) -> VolumeEntry {
    let c = columns(rng, i);
    let origin = [0, 1, 2].map(|_| (rng.unit() * 600.0 - 300.0) as f32);
    let o = Orientation::new(c, origin).unwrap_or_else(|e| panic!("orientation {i} {c:?}: {e}"));
    let data: Vec<u16> = (0..8).map(|_| rng.next() as u16).collect();
    let volume = Volume::new([2, 2, 2], [0.7, 0.7, 1.25], VoxelData::U16(data)).unwrap().with_orientation(o);
    let modality = [None, Some(Modality::Ct), Some(Modality::Mr)][i % 3];
    VolumeEntry::new(format!("o{i}"), Source::Upload, "DICOM".into(), volume, Vec::new()).with_modality(modality)
}

#[test]
fn random_orientations_read_back_intact_from_a_second_store_and_after_a_restart() {
    // Found at 7560a40: the loader renormalised directions on every load, f32 rounding changed
    // them, and about 22 % of oblique volumes were set aside as corrupt on a second read.
    // Eight stores of 250 each: a put looks through every name of its store, so one store of
    // 2000 would spend the test's time on that.
    const STORES: usize = 8;
    const PER_STORE: usize = 250;
    let mut rng = Rng(0x5eed_0f0b_119e);
    for s in 0..STORES {
        let tmp = TempDir::in_memory("orient");
        let (writer, reader) = (Store::open(&tmp.0, u64::MAX).unwrap(), Store::open(&tmp.0, u64::MAX).unwrap());
        let mut written = Vec::with_capacity(PER_STORE);
        for i in s * PER_STORE..(s + 1) * PER_STORE {
            let e = oriented(&mut rng, i);
            let put = writer.put(&e, &format!("o{i}"), |_| false).unwrap();
            assert!(put.new, "orientation {i} is new content");
            // The second process's read.
            let (got, _) = reader.load(&put.id).unwrap_or_else(|err| panic!("orientation {i}: {err}"));
            assert_eq!(got.hash, e.hash, "orientation {i}: same content hash");
            assert_eq!(got.volume, e.volume, "orientation {i}: same voxels and orientation");
            assert_eq!(
                got.volume.orientation().direction().to_cols_array().map(f32::to_bits),
                e.volume.orientation().direction().to_cols_array().map(f32::to_bits),
                "orientation {i}: the same bits"
            );
            written.push((put.id, e));
        }
        // A restart: a new instance on the same folder.
        drop((writer, reader));
        let restarted = Store::open(&tmp.0, u64::MAX).unwrap();
        assert_eq!(restarted.healed(), &voxcast_server::store::Healed::default(), "nothing to clean up");
        for (id, e) in &written {
            let (got, meta) = restarted.load(id).unwrap_or_else(|err| panic!("`{id}` after a restart: {err}"));
            assert_eq!((got.hash, meta.key, &got.volume), (e.hash, e.hash, &e.volume), "`{id}` after a restart");
            assert_eq!(got.stated_modality, e.stated_modality, "`{id}`");
        }
        assert_eq!(restarted.corrupt_count(), 0);
        assert_eq!(restarted.names().unwrap().len(), PER_STORE);
    }
}

/// A base volume and variants each differing from it in one voxel or one field of geometry.
fn variants() -> Vec<(&'static str, VolumeEntry)> {
    let dims = [4, 4, 4];
    let data: Vec<u16> = (0..64).map(|i| 100 + i * 37).collect();
    let o = Orientation::new([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], [10.0, -20.0, 30.0]).unwrap();
    let vol = |dims: [usize; 3], spacing: [f32; 3], data: VoxelData, o: Orientation| {
        Volume::new(dims, spacing, data).unwrap().with_orientation(o)
    };
    let base = vol(dims, [1.0, 1.0, 2.0], VoxelData::U16(data.clone()), o);
    let mut one_voxel = data.clone();
    one_voxel[37] += 1;
    let tilted = |axis: usize| {
        let mut c = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        // A component that is zero in this column (so the tilt survives normalising).
        c[axis][if axis == 2 { 0 } else { 2 }] = 1e-3;
        Orientation::new(c, [10.0, -20.0, 30.0]).unwrap()
    };
    let mut out = vec![
        ("base", base.clone()),
        ("one voxel", vol(dims, [1.0, 1.0, 2.0], VoxelData::U16(one_voxel), o)),
        ("voxel type", vol(dims, [1.0, 1.0, 2.0], VoxelData::F32(data.iter().map(|&v| f32::from(v)).collect()), o)),
        ("dims", vol([4, 8, 2], [1.0, 1.0, 2.0], VoxelData::U16(data.clone()), o)),
        ("spacing", vol(dims, [1.0, 1.0, 2.000_001], VoxelData::U16(data.clone()), o)),
        ("origin", base.clone().with_orientation(o.moved(Vec3::new(0.0, 0.0, 0.5)))),
        (
            "direction",
            base.clone().with_orientation(
                Orientation::new([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [10.0, -20.0, 30.0]).unwrap(),
            ),
        ),
    ];
    for (axis, what) in ["direction i", "direction j", "direction k"].into_iter().enumerate() {
        out.push((what, base.clone().with_orientation(tilted(axis))));
    }
    let mut entries: Vec<(&'static str, VolumeEntry)> = out
        .into_iter()
        .map(|(what, v)| (what, VolumeEntry::new("same name".into(), Source::Upload, "NRRD".into(), v, Vec::new())))
        .collect();
    let mr = VolumeEntry::new("same name".into(), Source::Upload, "NRRD".into(), base, Vec::new());
    entries.push(("modality", mr.with_modality(Some(Modality::Mr))));
    entries
}

#[test]
fn volumes_differing_in_one_voxel_or_one_geometry_field_share_no_id_etag_or_cache_entry() {
    let tmp = TempDir::new("variants");
    let s = AppState::with_store(config(), Some(Store::open(&tmp.0, u64::MAX).unwrap()));
    let variants = variants();
    let mut ids = Vec::new();
    for (what, e) in variants {
        let inserted = s.volumes.insert(e).unwrap();
        assert!(matches!(inserted, voxcast_server::volumes::Inserted::New(_)), "{what}: taken for another volume");
        let e = match inserted {
            voxcast_server::volumes::Inserted::New(e) | voxcast_server::volumes::Inserted::Existing(e) => e,
        };
        ids.push((what, e.id.clone(), e.hash));
    }
    let hashes: HashSet<u128> = ids.iter().map(|(_, _, h)| *h).collect();
    assert_eq!(hashes.len(), ids.len(), "content hashes: {ids:?}");
    assert_eq!(s.volumes.store().unwrap().names().unwrap().len(), ids.len(), "one store object and name each");
    let app = app(s.clone());
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let (mut volume_tags, mut render_tags) = (HashSet::new(), HashSet::new());
    let ok = |r: &crate::common::Reply, what: &str| {
        assert_eq!(r.status, axum::http::StatusCode::OK, "{what}: {}", String::from_utf8_lossy(&r.body));
    };
    for (what, id, hash) in &ids {
        let info = rt.block_on(get(&app, &format!("/api/volumes/{id}")));
        assert_eq!(info.json()["content_hash"], hex(*hash), "{what}");
        let data = rt.block_on(get(&app, &format!("/api/volumes/{id}/data")));
        ok(&data, what);
        assert!(volume_tags.insert(data.header("etag").to_owned()), "{what}: volume ETag shared");
        let r = rt.block_on(get(&app, &format!("/api/render?volume={id}&width=16&height=16&pipeline=levoy")));
        ok(&r, what);
        assert!(render_tags.insert(r.header("etag").to_owned()), "{what}: render ETag shared");
    }
    let stats = s.cache.stats();
    assert_eq!((stats.misses, stats.hits), (ids.len() as u64, 0), "one RGBO volume built per variant, none shared");
    for (what, id, _) in &ids {
        let r = rt.block_on(get(&app, &format!("/api/render?volume={id}&width=16&height=16&quality=auto")));
        ok(&r, what);
        assert!(render_tags.insert(r.header("etag").to_owned()), "{what}: auto render ETag shared");
    }
    assert_eq!(s.features.len(), ids.len(), "one auto-feature entry per variant");
}

/// Writes `entry` into `dir` as store version 2 wrote it (64-byte header, orientation in the
/// metadata, keyed and checked by the old hash) under the name `id`; its old key.
pub(crate) fn write_v2(dir: &std::path::Path, entry: &VolumeEntry, id: &str) -> u128 {
    let v = &entry.volume;
    let d = v.orientation().direction();
    let written = StoredOrientation {
        columns: [d.x_axis.to_array(), d.y_axis.to_array(), d.z_axis.to_array()],
        origin: v.orientation().origin().to_array(),
    };
    let voxels = voxcast_formats::vxcv::voxel_bytes(v, 0, v.voxel_count());
    let key = store_v2::store_key(
        store_v2::content_hash(v.voxel_type(), v.dims(), v.spacing().to_array(), &voxels, &written),
        &written,
    );
    let meta =
        voxcast_server::store::Metadata { orientation: Some(written), ..voxcast_server::store::metadata_of(entry) };
    let json = serde_json::to_vec(&meta).unwrap();
    let offset = (64 + json.len()).div_ceil(64) * 64;
    let (lo, hi) = v.value_range();
    let mut head = Vec::new();
    head.extend_from_slice(b"VXCV");
    head.extend_from_slice(&2u32.to_le_bytes());
    let code: u32 = match v.voxel_type() {
        voxcast_core::VoxelType::U8 => 0,
        voxcast_core::VoxelType::U16 => 1,
        voxcast_core::VoxelType::F32 => 2,
    };
    head.extend_from_slice(&code.to_le_bytes());
    for x in v.dims() {
        head.extend_from_slice(&(x as u32).to_le_bytes());
    }
    for x in v.spacing().to_array().into_iter().chain([lo, hi]) {
        head.extend_from_slice(&x.to_le_bytes());
    }
    head.extend_from_slice(&(offset as u32).to_le_bytes());
    head.extend_from_slice(&(voxels.len() as u64).to_le_bytes());
    head.extend_from_slice(&(json.len() as u32).to_le_bytes());
    head.extend_from_slice(&store_v2::check_word(&head, &json).to_le_bytes());
    head.extend_from_slice(&json);
    head.resize(offset, 0);
    head.extend_from_slice(&voxels);
    for sub in ["objects", "names", "corrupt"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    std::fs::write(dir.join("objects").join(format!("{}.vxcv", hex(key))), head).unwrap();
    std::fs::write(dir.join("names").join(id), format!("{}\n", hex(key))).unwrap();
    key
}

#[test]
fn a_version_2_store_is_migrated_on_open_and_keeps_every_volume() {
    let tmp = TempDir::new("v2");
    let mut rng = Rng(27);
    // Oblique ones (those the version 2 reader lost a fifth of), an axis-aligned one, and one
    // whose voxels were damaged on disk.
    let entries: Vec<VolumeEntry> = (0..40).map(|i| oriented(&mut rng, i)).collect();
    let mut old_keys = Vec::new();
    for (i, e) in entries.iter().enumerate() {
        old_keys.push(write_v2(&tmp.0, e, &format!("old-{i}")));
    }
    let damaged = VolumeEntry::new(
        "damaged".into(),
        Source::File,
        "raw".into(),
        Volume::new([2, 2, 2], [1.0; 3], VoxelData::U8(vec![1, 2, 3, 4, 5, 6, 7, 8])).unwrap(),
        Vec::new(),
    );
    let damaged_key = write_v2(&tmp.0, &damaged, "damaged");
    let path = tmp.0.join("objects").join(format!("{}.vxcv", hex(damaged_key)));
    let mut bytes = std::fs::read(&path).unwrap();
    *bytes.last_mut().unwrap() ^= 1;
    std::fs::write(&path, bytes).unwrap();

    let store = Store::open(&tmp.0, u64::MAX).unwrap();
    let healed = store.healed().clone();
    assert_eq!((healed.migrated, healed.migration_failed), (40, 1), "{healed:?}");
    for (i, e) in entries.iter().enumerate() {
        let id = format!("old-{i}");
        assert_eq!(store.key_of(&id), Some(e.hash), "`{id}` is named by its new key");
        let (got, _) = store.load(&id).unwrap_or_else(|err| panic!("`{id}`: {err}"));
        assert_eq!((&got.volume, got.hash, got.stated_modality), (&e.volume, e.hash, e.stated_modality), "`{id}`");
        assert!(!tmp.0.join("objects").join(format!("{}.vxcv", hex(old_keys[i]))).exists(), "`{id}`: old file gone");
    }
    assert!(tmp.0.join("corrupt").join(format!("{}.vxcv", hex(damaged_key))).exists(), "the damaged one set aside");
    // Idempotent: a second open finds nothing to migrate; the orphaned name of the damaged one
    // stays (it names nothing servable, and is listed by no replica).
    drop(store);
    let again = Store::open(&tmp.0, u64::MAX).unwrap();
    assert_eq!((again.healed().migrated, again.healed().migration_failed), (0, 0));
    assert_eq!(again.bytes().unwrap(), entries.iter().map(|e| again.meta(e.hash).unwrap().file_bytes).sum::<u64>());
}
