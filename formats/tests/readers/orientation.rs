//! Orientation from every file: each reader's source of direction cosines and origin, checked
//! against patient positions worked out by hand; malformed orientations refused; and the same
//! anatomy stored permuted, flipped or oblique renders the image of it stored axis-aligned.
//! Runs natively and on wasm32 (`scripts/test.sh`, in Node), where the viewer parses dropped files.

use crate::common::*;
use glam::{Mat3, Quat, Vec3};
use voxcast_core::{
    Image, OrbitCamera, Orientation, Pipeline, Preset, Projection, RenderSettings, Volume, VoxelData, render,
};
use voxcast_formats::{
    Loaded, NoDataFiles, ScalarType, parse_metaimage, parse_nifti, parse_nrrd, parse_vtk_legacy, parse_vtkjs,
};

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-4
}

fn assert_positions(l: &Loaded, expected: impl Fn(Vec3) -> Vec3, ctx: &str) {
    let [nx, ny, nz] = l.volume.dims();
    for p in [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z, Vec3::new(nx as f32 - 1.0, ny as f32 - 1.0, nz as f32 - 1.0)] {
        let got = l.volume.patient_from_voxel(p);
        assert!(close(got, expected(p)), "{ctx}: voxel {p}: {got} vs {}; notes {:?}", expected(p), l.notes);
    }
}

// ---- NIfTI -----------------------------------------------------------------------------------

/// Sets NIfTI header fields of a file written by `Nifti::write` (little-endian).
fn set_f32(file: &mut [u8], at: usize, v: f32) {
    file[at..at + 4].copy_from_slice(&v.to_le_bytes());
}
fn set_i16(file: &mut [u8], at: usize, v: i16) {
    file[at..at + 2].copy_from_slice(&v.to_le_bytes());
}

fn nifti_u8(dims: [usize; 3], pixdim: [f32; 3]) -> Vec<u8> {
    let mut n = Nifti::new(dims, ScalarType::U8);
    n.pixdim = pixdim;
    n.write(&vec![7u8; count(dims)])
}

/// A NIfTI with `sform_code` and the RAS affine `rows` (3 x 4).
fn with_sform(mut file: Vec<u8>, code: i16, rows: [[f32; 4]; 3]) -> Vec<u8> {
    set_i16(&mut file, 254, code);
    for (r, row) in rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            set_f32(&mut file, 280 + 16 * r + 4 * c, *v);
        }
    }
    file
}

fn with_qform(mut file: Vec<u8>, code: i16, bcd: [f32; 3], offset: [f32; 3], qfac: f32) -> Vec<u8> {
    set_i16(&mut file, 252, code);
    for (i, v) in bcd.iter().chain(&offset).enumerate() {
        set_f32(&mut file, 256 + 4 * i, *v);
    }
    set_f32(&mut file, 76, qfac);
    file
}

/// RAS to LPS.
fn lps(v: Vec3) -> Vec3 {
    Vec3::new(-v.x, -v.y, v.z)
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn nifti_sform_permuted_flipped_and_oblique() {
    let dims = [3, 4, 5];
    // i -> 2 mm towards anterior (+y RAS), j -> 0.5 mm along -x RAS (towards the left), k -> 3 mm
    // inferior; origin (10, -20, 30) RAS.
    let rows = [[0.0, -0.5, 0.0, 10.0], [2.0, 0.0, 0.0, -20.0], [0.0, 0.0, -3.0, 30.0]];
    let l = parse_nifti(&with_sform(nifti_u8(dims, [2.0, 0.5, 3.0]), 2, rows)).unwrap();
    assert_eq!(l.volume.orientation().code(), "ALI");
    assert_eq!(l.volume.spacing().to_array(), [2.0, 0.5, 3.0]);
    let affine = |p: Vec3| {
        let r = |row: [f32; 4]| row[0] * p.x + row[1] * p.y + row[2] * p.z + row[3];
        lps(Vec3::new(r(rows[0]), r(rows[1]), r(rows[2])))
    };
    assert_positions(&l, affine, "sform");
    assert!(l.notes.iter().any(|n| n.contains("sform (sform_code 2)") && n.contains("ALI")), "{:?}", l.notes);
    assert!(!l.notes.iter().any(|n| n.contains("dropped")), "{:?}", l.notes);

    // Oblique: a rotation by 30 degrees about (1, 1, 1) times the voxel size, sform_code 4.
    let r = Mat3::from_axis_angle(Vec3::ONE.normalize(), 30f32.to_radians());
    let s = Vec3::new(1.5, 1.0, 2.5);
    let m = Mat3::from_cols(r.x_axis * s.x, r.y_axis * s.y, r.z_axis * s.z);
    let rows = [0, 1, 2].map(|i| [m.row(i).x, m.row(i).y, m.row(i).z, [5.0, 6.0, 7.0][i]]);
    let l = parse_nifti(&with_sform(nifti_u8(dims, s.to_array()), 4, rows)).unwrap();
    assert_positions(&l, |p| lps(m * p + Vec3::new(5.0, 6.0, 7.0)), "oblique sform");
    assert!(!l.volume.orientation().is_axis_aligned());
    assert!(l.notes.iter().any(|n| n.contains("oblique")), "{:?}", l.notes);
    // The sform wins over a qform.
    let both = with_qform(with_sform(nifti_u8(dims, s.to_array()), 4, rows), 1, [0.0, 0.0, 1.0], [0.0; 3], 1.0);
    assert_eq!(parse_nifti(&both).unwrap().volume.orientation(), l.volume.orientation());
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn nifti_qform_quaternion_and_qfac_and_method_one() {
    let dims = [3, 4, 5];
    let h = std::f32::consts::FRAC_1_SQRT_2;
    // 90 degrees about z: i -> +y (anterior), j -> -x (RAS: left); qfac -1 flips k: inferior.
    let file = with_qform(nifti_u8(dims, [1.0, 2.0, 3.0]), 1, [0.0, 0.0, h], [10.0, 20.0, 30.0], -1.0);
    let l = parse_nifti(&file).unwrap();
    assert_eq!(l.volume.orientation().code(), "ALI");
    let expected = |p: Vec3| lps(Vec3::new(10.0 - 2.0 * p.y, 20.0 + p.x, 30.0 - 3.0 * p.z));
    assert_positions(&l, expected, "qform");
    assert!(l.notes.iter().any(|n| n.contains("qform (qform_code 1)")), "{:?}", l.notes);
    // qfac +1 (and 0, which the standard reads as 1): k superior.
    for qfac in [1.0, 0.0] {
        let file = with_qform(nifti_u8(dims, [1.0, 2.0, 3.0]), 1, [0.0, 0.0, h], [0.0; 3], qfac);
        assert_eq!(parse_nifti(&file).unwrap().volume.orientation().code(), "ALS", "qfac {qfac}");
    }
    // A qform code 0 is not read: method 1, the voxel grid along R, A, S.
    let file = with_qform(nifti_u8(dims, [1.0, 2.0, 3.0]), 0, [0.0, 0.0, h], [10.0, 20.0, 30.0], 1.0);
    let l = parse_nifti(&file).unwrap();
    assert_eq!(l.volume.orientation().code(), "RAS");
    assert_eq!(l.volume.orientation().origin(), Vec3::ZERO);
    assert!(l.notes.iter().any(|n| n.contains("method 1")), "{:?}", l.notes);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn nifti_qform_only_oblique_with_qfac_is_the_rotation_it_encodes() {
    let dims = [3, 4, 5];
    let pixdim = Vec3::new(1.5, 0.8, 2.5);
    // 50 degrees about a skew axis: no voxel axis runs along a patient axis. The quaternion is
    // (cos 25°, sin 25° axis); the expected matrix is Rodrigues' (glam's axis-angle), not the
    // reader's quaternion formula.
    let axis = Vec3::new(1.0, -2.0, 2.0) / 3.0;
    let bcd = (axis * 25f32.to_radians().sin()).to_array();
    let r = Mat3::from_axis_angle(axis, 50f32.to_radians());
    let offset = Vec3::new(-12.0, 7.5, 31.0);
    let ras_to_lps = Mat3::from_diagonal(Vec3::new(-1.0, -1.0, 1.0));
    for qfac in [-1.0f32, 1.0] {
        // Only a qform: the writer leaves sform_code 0.
        let l = parse_nifti(&with_qform(nifti_u8(dims, pixdim.to_array()), 2, bcd, offset.to_array(), qfac)).unwrap();
        let flip = Mat3::from_diagonal(Vec3::new(1.0, 1.0, qfac));
        let want = ras_to_lps * r * flip;
        let o = l.volume.orientation();
        for (a, (got, want)) in [
            (o.direction().x_axis, want.x_axis),
            (o.direction().y_axis, want.y_axis),
            (o.direction().z_axis, want.z_axis),
        ]
        .into_iter()
        .enumerate()
        {
            assert!(close(got, want), "qfac {qfac}: direction of voxel axis {a}: {got} vs {want}");
        }
        assert!(close(o.origin(), lps(offset)), "qfac {qfac}: origin {}", o.origin());
        assert!(!o.is_axis_aligned(), "qfac {qfac}");
        assert_eq!(o.direction().determinant().signum(), qfac, "qfac {qfac} sets the handedness");
        assert_positions(&l, |p| lps(offset + r * (flip * (p * pixdim))), &format!("oblique qform, qfac {qfac}"));
        assert!(l.notes.iter().any(|n| n.contains("qform (qform_code 2)") && n.contains("oblique")), "{:?}", l.notes);
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn nifti_malformed_orientation_is_refused() {
    let dims = [3, 4, 5];
    let base = || nifti_u8(dims, [1.0; 3]);
    let nan = with_sform(base(), 1, [[f32::NAN, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]);
    let e = parse_nifti(&nan).unwrap_err().to_string();
    assert!(e.contains("sform") && e.contains("finite"), "{e}");
    let coplanar = with_sform(base(), 1, [[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]);
    let e = parse_nifti(&coplanar).unwrap_err().to_string();
    assert!(e.contains("sform") && e.contains("coplanar"), "{e}");
    let zero = with_sform(base(), 1, [[0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]);
    let e = parse_nifti(&zero).unwrap_err().to_string();
    assert!(e.contains("voxel axis 0 is zero"), "{e}");
    let origin = with_sform(base(), 1, [[1.0, 0.0, 0.0, f32::INFINITY], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]);
    assert!(parse_nifti(&origin).unwrap_err().to_string().contains("finite"));
    let quat = with_qform(base(), 1, [f32::NAN, 0.0, 0.0], [0.0; 3], 1.0);
    let e = parse_nifti(&quat).unwrap_err().to_string();
    assert!(e.contains("qform") && e.contains("quaternion"), "{e}");
}

// ---- NRRD ------------------------------------------------------------------------------------

fn nrrd(extra: &str) -> Vec<u8> {
    cat(&format!("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 3 4 5\n{extra}encoding: raw\n\n"), &[9u8; 60])
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn nrrd_space_directions_and_origin_in_every_named_space() {
    let dirs = "space directions: (0,2,0) (-0.5,0,0) (0,0,-3)\nspace origin: (10,-20,30)\n";
    let hand = |p: Vec3| Vec3::new(10.0 - 0.5 * p.y, -20.0 + 2.0 * p.x, 30.0 - 3.0 * p.z);
    for (space, signs, code) in [
        ("left-posterior-superior", Vec3::new(1.0, 1.0, 1.0), "PRI"),
        ("LPS", Vec3::new(1.0, 1.0, 1.0), "PRI"),
        ("right-anterior-superior", Vec3::new(-1.0, -1.0, 1.0), "ALI"),
        ("RAS", Vec3::new(-1.0, -1.0, 1.0), "ALI"),
        ("left-anterior-superior", Vec3::new(1.0, -1.0, 1.0), "ARI"),
        ("LAS", Vec3::new(1.0, -1.0, 1.0), "ARI"),
        ("3D-right-handed", Vec3::ONE, "PRI"),
        ("scanner-xyz", Vec3::ONE, "PRI"),
    ] {
        let l = parse_nrrd(&nrrd(&format!("space: {space}\n{dirs}")), NoDataFiles).unwrap();
        assert_eq!(l.volume.orientation().code(), code, "{space}");
        assert_eq!(l.volume.spacing().to_array(), [2.0, 0.5, 3.0], "spacing stays the norm ({space})");
        assert_positions(&l, |p| hand(p) * signs, space);
        if space.starts_with("3D") || space == "scanner-xyz" {
            assert!(l.notes.iter().any(|n| n.contains("no anatomical meaning")), "{:?}", l.notes);
        }
    }
    // Oblique (the FLAIR case): unit directions kept, spacing the norms.
    let l = parse_nrrd(
        &nrrd("space: LPS\nspace directions: (0,1.2,1.6) (3,0,0) (0,-1.6,1.2)\nspace origin: (1,2,3)\n"),
        NoDataFiles,
    )
    .unwrap();
    assert_eq!(l.volume.spacing().to_array(), [2.0, 3.0, 2.0]);
    assert_positions(
        &l,
        |p| Vec3::new(1.0 + 3.0 * p.y, 2.0 + 1.2 * p.x - 1.6 * p.z, 3.0 + 1.6 * p.x + 1.2 * p.z),
        "oblique",
    );
    // An origin alone places the axis-aligned grid; without space, LPS with a note.
    let l = parse_nrrd(&nrrd("spacings: 1 2 3\nspace origin: (5,6,7)\n"), NoDataFiles).unwrap();
    assert_positions(&l, |p| Vec3::new(5.0 + p.x, 6.0 + 2.0 * p.y, 7.0 + 3.0 * p.z), "origin only");
    assert!(l.notes.iter().any(|n| n.contains("taken as LPS")), "{:?}", l.notes);
    // Neither: the identity, no orientation note.
    let l = parse_nrrd(&nrrd("spacings: 1 1 1\n"), NoDataFiles).unwrap();
    assert_eq!(*l.volume.orientation(), Orientation::IDENTITY);
    assert!(!l.notes.iter().any(|n| n.contains("orientation")), "{:?}", l.notes);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn nrrd_malformed_orientation_is_refused() {
    for (extra, needle) in [
        ("space: LPS\nspace directions: (1,0,0) (2,0,0) (0,0,1)\n", "coplanar"),
        ("space: LPS\nspace directions: (0,0,0) (0,1,0) (0,0,1)\n", "spacing"),
        ("space: LPS\nspace directions: (1,0,0) (0,1,0) (0,0,nan)\n", "finite"),
        ("space: upside-down\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n", "not a NRRD space"),
        ("space: LPS\nspace directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (1,2)\n", "space origin"),
        ("space: LPS\nspace directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (1,2,inf)\n", "space origin"),
    ] {
        let e = parse_nrrd(&nrrd(extra), NoDataFiles).unwrap_err().to_string();
        assert!(e.contains(needle), "{extra}: {e}");
    }
}

// ---- MetaImage -------------------------------------------------------------------------------

fn mha(extra: &str) -> Vec<u8> {
    cat(
        &format!(
            "NDims = 3\nDimSize = 3 4 5\nElementSpacing = 2 0.5 3\n{extra}ElementType = MET_UCHAR\nElementDataFile = LOCAL\n"
        ),
        &[9u8; 60],
    )
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn metaimage_transform_matrix_offset_and_anatomical_code() {
    // MetaIO's order: each three numbers are one voxel axis's direction.
    let l = parse_metaimage(&mha("TransformMatrix = 0 1 0 -1 0 0 0 0 -1\nOffset = 10 -20 30\n"), NoDataFiles).unwrap();
    assert_eq!(l.volume.orientation().code(), "PRI");
    assert_positions(&l, |p| Vec3::new(10.0 - 0.5 * p.y, -20.0 + 2.0 * p.x, 30.0 - 3.0 * p.z), "TransformMatrix");
    for key in ["Rotation", "Orientation"] {
        let l =
            parse_metaimage(&mha(&format!("{key} = 0 1 0 -1 0 0 0 0 -1\nOrigin = 10 -20 30\n")), NoDataFiles).unwrap();
        assert_eq!(l.volume.orientation().code(), "PRI", "{key}");
        assert_eq!(l.volume.orientation().origin(), Vec3::new(10.0, -20.0, 30.0));
    }
    let l = parse_metaimage(&mha("Position = 1 2 3\n"), NoDataFiles).unwrap();
    assert_positions(&l, |p| Vec3::new(1.0 + 2.0 * p.x, 2.0 + 0.5 * p.y, 3.0 + 3.0 * p.z), "Position");
    // ITK's codes name where each axis comes from: RAI is the identity (towards L, P, S), and
    // LPI (from L, from P, from I) points towards R, A, S.
    let l = parse_metaimage(&mha("AnatomicalOrientation = RAI\n"), NoDataFiles).unwrap();
    assert!(l.volume.orientation().is_identity_direction());
    let l = parse_metaimage(&mha("AnatomicalOrientation = LPI\nOffset = 0 0 0\n"), NoDataFiles).unwrap();
    assert_eq!(l.volume.orientation().code(), "RAS");
    let l = parse_metaimage(&mha("AnatomicalOrientation = SRA\n"), NoDataFiles).unwrap();
    assert_eq!(l.volume.orientation().code(), "ILP");
    // A code against the matrix: noted, the matrix wins; unknown letters are ignored.
    let l = parse_metaimage(&mha("TransformMatrix = 1 0 0 0 1 0 0 0 1\nAnatomicalOrientation = LPS\n"), NoDataFiles)
        .unwrap();
    assert!(l.volume.orientation().is_identity_direction());
    assert!(l.notes.iter().any(|n| n.contains("disagrees")), "{:?}", l.notes);
    let l = parse_metaimage(&mha("AnatomicalOrientation = ???\n"), NoDataFiles).unwrap();
    assert_eq!(*l.volume.orientation(), Orientation::IDENTITY);
    for (extra, needle) in [
        ("AnatomicalOrientation = RRI\n", "AnatomicalOrientation"),
        ("TransformMatrix = 1 0 0 1 0 0 0 0 1\n", "coplanar"),
        ("TransformMatrix = 1 0 0 0 1 0 0 0\n", "expected 9"),
        ("TransformMatrix = 1 0 0 0 1 0 0 0 nan\n", "finite"),
        ("Offset = 1 2\n", "Offset"),
    ] {
        let e = parse_metaimage(&mha(extra), NoDataFiles).unwrap_err().to_string();
        assert!(e.contains(needle), "{extra}: {e}");
    }
}

// ---- VTK -------------------------------------------------------------------------------------

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn vtk_legacy_origin_and_direction_and_vtkjs() {
    let vtk = |extra: &str| {
        cat(
            &format!(
                "# vtk DataFile Version 5.1\nhead\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 3 4 5\n\
                 SPACING 2 0.5 3\nORIGIN 10 -20 30\n{extra}POINT_DATA 60\nSCALARS s unsigned_char 1\nLOOKUP_TABLE default\n"
            ),
            &[9u8; 60],
        )
    };
    // Row-major as VTK 9 writes a vtkMatrix3x3: column a is axis a's direction.
    let l = parse_vtk_legacy(&vtk("DIRECTION 0 -1 0 1 0 0 0 0 -1\n")).unwrap();
    assert_eq!(l.volume.orientation().code(), "PRI");
    assert_positions(&l, |p| Vec3::new(10.0 - 0.5 * p.y, -20.0 + 2.0 * p.x, 30.0 - 3.0 * p.z), "DIRECTION");
    let l = parse_vtk_legacy(&vtk("")).unwrap();
    assert_positions(&l, |p| Vec3::new(10.0 + 2.0 * p.x, -20.0 + 0.5 * p.y, 30.0 + 3.0 * p.z), "ORIGIN");
    for (extra, needle) in [("DIRECTION 1 1 0 0 0 0 0 0 1\n", "coplanar"), ("DIRECTION 1 0 0\n", "expected 9")] {
        let e = parse_vtk_legacy(&vtk(extra)).unwrap_err().to_string();
        assert!(e.contains(needle), "{extra}: {e}");
    }

    // vtk.js keeps the matrix column-major: each three are one axis.
    let index = |direction: &str| {
        format!(
            r#"{{"vtkClass": "vtkImageData", "origin": [10, -20, 30], "spacing": [2, 0.5, 3], "extent": [0, 2, 0, 3, 0, 4],
                "direction": {direction}, "pointData": {{"arrays": [{{"data": {{"numberOfComponents": 1, "name": "s",
                "vtkClass": "vtkDataArray", "dataType": "Uint8Array", "ref": {{"registration": "setScalars",
                "encode": "LittleEndian", "basepath": "data", "id": "abc"}}, "size": 60}}}}]}}}}"#
        )
    };
    let mut files = Files::new(&[("data/abc", vec![9u8; 60])]);
    let l = parse_vtkjs(index("[0, 1, 0, -1, 0, 0, 0, 0, -1]").as_bytes(), files.resolver()).unwrap();
    assert_eq!(l.volume.orientation().code(), "PRI");
    assert_positions(&l, |p| Vec3::new(10.0 - 0.5 * p.y, -20.0 + 2.0 * p.x, 30.0 - 3.0 * p.z), "vtk.js");
    let e = parse_vtkjs(index("[1, 0, 0, 1, 0, 0, 0, 0, 1]").as_bytes(), files.resolver()).unwrap_err().to_string();
    assert!(e.contains("coplanar"), "{e}");
}

// ---- The same anatomy, however stored, renders the same ----------------------------------------

/// An asymmetric head in patient mm about its centre (crown superior, nose anterior, an ear on
/// the left), 0 far out and a plateau of 0.85 inside, so every grid covering it has the same
/// value range (the transfer function is relative to it).
fn anatomy(p: Vec3) -> f32 {
    let blob = |c: Vec3, sigma: f32, a: f32| a * (-(p - c).length_squared() / (2.0 * sigma * sigma)).exp();
    let v = blob(Vec3::ZERO, 6.0, 1.0)
        + blob(Vec3::new(0.0, -8.0, 2.0), 2.5, 0.5)
        + blob(Vec3::new(0.0, 0.0, 9.0), 3.0, 0.4)
        + blob(Vec3::new(7.0, 1.0, -3.0), 2.5, 0.45);
    (v - 0.05).clamp(0.0, 0.85)
}

/// The anatomy on `dims` voxels of `spacing` whose axes point along the columns of `rigid` (LPS),
/// centred on the patient origin: the voxels (x fastest) and the LPS origin of voxel 0.
fn sample(dims: [usize; 3], spacing: Vec3, rigid: Mat3) -> (Vec<f32>, Vec3) {
    let c = (Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) - Vec3::ONE) * 0.5;
    let mut out = Vec::new();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                out.push(anatomy(rigid * ((Vec3::new(i as f32, j as f32, k as f32) - c) * spacing)));
            }
        }
    }
    (out, rigid * (-c * spacing))
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn images(volume: &Volume) -> Vec<Image> {
    let tf = Preset::CtSkin.transfer_function();
    let cams = [
        OrbitCamera::default(),
        OrbitCamera {
            azimuth_deg: 40.0,
            elevation_deg: -30.0,
            projection: Projection::Orthographic,
            ..OrbitCamera::default()
        },
    ];
    let base = RenderSettings { width: 40, height: 40, parallel: false, ..RenderSettings::default() };
    let mut out = Vec::new();
    for cam in &cams {
        for s in [base, RenderSettings { pipeline: Pipeline::Levoy, ..base }] {
            out.push(render(volume, &tf, cam, &s).unwrap().image);
        }
    }
    out
}

/// `(worst mean, worst max)` channel difference over the views.
fn difference(a: &[Image], b: &[Image]) -> (f64, u8) {
    a.iter().zip(b).fold((0.0, 0), |(m, x), (a, b)| {
        let (mean, max) = a.difference(b);
        (m.max(mean), x.max(max))
    })
}

/// A NIfTI (float32) of `voxels` whose voxel axes point along `m`'s columns (LPS) with `spacing`.
fn nifti_of(dims: [usize; 3], spacing: Vec3, m: Mat3, origin: Vec3, voxels: &[f32]) -> Vec<u8> {
    let mut n = Nifti::new(dims, ScalarType::F32);
    n.pixdim = spacing.to_array();
    let a = Mat3::from_cols(m.x_axis * spacing.x, m.y_axis * spacing.y, m.z_axis * spacing.z);
    let ras = [-1.0, -1.0, 1.0];
    let rows = [0, 1, 2].map(|i| {
        let r = a.row(i) * ras[i];
        [r.x, r.y, r.z, origin[i] * ras[i]]
    });
    with_sform(n.write(&f32_bytes(voxels)), 2, rows)
}

/// The same NIfTI with only a qform (sform_code 0): the RAS matrix as a unit quaternion
/// (`a >= 0`), with qfac -1 and the k column negated first when `m` is left-handed.
fn nifti_qform_of(dims: [usize; 3], spacing: Vec3, m: Mat3, origin: Vec3, voxels: &[f32]) -> Vec<u8> {
    let mut n = Nifti::new(dims, ScalarType::F32);
    n.pixdim = spacing.to_array();
    let ras = Vec3::new(-1.0, -1.0, 1.0);
    let r = Mat3::from_diagonal(ras) * m;
    let qfac = if r.determinant() < 0.0 { -1.0 } else { 1.0 };
    let q = Quat::from_mat3(&(r * Mat3::from_diagonal(Vec3::new(1.0, 1.0, qfac))));
    let q = if q.w < 0.0 { -q } else { q };
    with_qform(n.write(&f32_bytes(voxels)), 1, [q.x, q.y, q.z], (origin * ras).to_array(), qfac)
}

fn nrrd_of(dims: [usize; 3], spacing: Vec3, m: Mat3, origin: Vec3, voxels: &[f32]) -> Vec<u8> {
    let v = |c: Vec3| format!("({},{},{})", c.x, c.y, c.z);
    let header = format!(
        "NRRD0004\ntype: float\ndimension: 3\nsizes: {} {} {}\nspace: left-posterior-superior\n\
         space directions: {} {} {}\nspace origin: {}\nendian: little\nencoding: raw\n\n",
        dims[0],
        dims[1],
        dims[2],
        v(m.x_axis * spacing.x),
        v(m.y_axis * spacing.y),
        v(m.z_axis * spacing.z),
        v(origin)
    );
    cat(&header, &f32_bytes(voxels))
}

fn mha_of(dims: [usize; 3], spacing: Vec3, m: Mat3, origin: Vec3, voxels: &[f32]) -> Vec<u8> {
    let c = m.to_cols_array();
    let header = format!(
        "NDims = 3\nDimSize = {} {} {}\nElementSpacing = {} {} {}\nTransformMatrix = {}\nOffset = {} {} {}\n\
         AnatomicalOrientation = ???\nElementType = MET_FLOAT\nElementDataFile = LOCAL\n",
        dims[0],
        dims[1],
        dims[2],
        spacing.x,
        spacing.y,
        spacing.z,
        c.map(|x| x.to_string()).join(" "),
        origin.x,
        origin.y,
        origin.z
    );
    cat(&header, &f32_bytes(voxels))
}

type Writer = fn([usize; 3], Vec3, Mat3, Origin, &[f32]) -> Vec<u8>;
type Origin = Vec3;

fn parse(name: &str, bytes: &[u8]) -> Loaded {
    match name {
        "nifti" | "nifti qform" => parse_nifti(bytes),
        "nrrd" => parse_nrrd(bytes, NoDataFiles),
        _ => parse_metaimage(bytes, NoDataFiles),
    }
    .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The slices of `stored` (`lps`'s anatomy with voxel axes along the columns of `m`, a signed
/// permutation) equal `lps`'s, byte for byte, in both display conventions.
fn same_slices(lps: &Volume, stored: &Volume, m: Mat3, what: &str) {
    use voxcast_core::slice::{Convention, SliceAxis, render_slice, slice_count};
    let (lo, hi) = lps.value_range();
    let window = voxcast_core::window::Window::spanning(lo, hi);
    for (a, axis) in SliceAxis::ALL.into_iter().enumerate() {
        let t = (0..3).find(|&t| m.col(t)[a] != 0.0).unwrap();
        let flipped = m.col(t)[a] < 0.0;
        let count = slice_count(lps, axis);
        for index in [0, count / 3, count - 1] {
            let there = if flipped { count - 1 - index } else { index };
            for convention in Convention::ALL {
                let want = render_slice(lps, axis, index, window, convention).unwrap();
                let got = render_slice(stored, SliceAxis::ALL[t], there, window, convention).unwrap();
                assert!(got == want, "{what}: {convention:?} slice {index} across {axis:?}");
            }
        }
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_same_anatomy_stored_permuted_flipped_or_oblique_renders_the_same_image() {
    let dims = [20usize, 22, 24];
    let spacing = Vec3::new(1.0, 1.1, 1.2);
    let (voxels, _) = sample(dims, spacing, Mat3::IDENTITY);
    let lps = Volume::new(dims, spacing.to_array(), VoxelData::F32(voxels)).unwrap();
    let reference = images(&lps);
    let writers: [(&str, Writer); 4] =
        [("nifti", nifti_of), ("nifti qform", nifti_qform_of), ("nrrd", nrrd_of), ("mha", mha_of)];
    let qform_only = |name: &str, l: &Loaded| {
        if name == "nifti qform" {
            assert!(l.notes.iter().any(|n| n.contains("qform (qform_code 1)")), "{:?}", l.notes);
        }
    };

    // Permuted and flipped: i towards inferior, j towards the right, k towards posterior (a
    // rotation), or towards anterior (with a reflection: qfac -1 in the qform).
    let (d, s) = ([dims[2], dims[0], dims[1]], Vec3::new(spacing.z, spacing.x, spacing.y));
    for (m, code) in [
        (Mat3::from_cols(Vec3::NEG_Z, Vec3::NEG_X, Vec3::Y), "IRP"),
        (Mat3::from_cols(Vec3::NEG_Z, Vec3::NEG_X, Vec3::NEG_Y), "IRA"),
    ] {
        let (voxels, origin) = sample(d, s, m);
        for (name, write) in writers {
            let l = parse(name, &write(d, s, m, origin, &voxels));
            assert_eq!(l.volume.orientation().code(), code, "{name}");
            qform_only(name, &l);
            let (mean, max) = difference(&reference, &images(&l.volume));
            eprintln!("{name} permuted and flipped ({code}): worst mean {mean:.4}, max {max}");
            assert_eq!((mean, max), (0.0, 0), "{name} {code}: a signed permutation renders exactly the same images");
            same_slices(&lps, &l.volume, m, &format!("{name} {code}"));
        }
    }

    // Oblique: 30 degrees about a skew axis, with a reflection, on a 1 mm grid.
    let cube = [32usize; 3];
    let (voxels, _) = sample(cube, Vec3::ONE, Mat3::IDENTITY);
    let reference = images(&Volume::new(cube, [1.0; 3], VoxelData::F32(voxels)).unwrap());
    let m = Mat3::from_axis_angle(Vec3::new(1.0, 0.4, -0.3).normalize(), 30f32.to_radians())
        * Mat3::from_diagonal(Vec3::new(1.0, 1.0, -1.0));
    let (voxels, origin) = sample(cube, Vec3::ONE, m);
    let dropped = images(&Volume::new(cube, [1.0; 3], VoxelData::F32(voxels.clone())).unwrap());
    let (dropped_mean, _) = difference(&reference, &dropped);
    for (name, write) in writers {
        let l = parse(name, &write(cube, Vec3::ONE, m, origin, &voxels));
        assert!(!l.volume.orientation().is_axis_aligned(), "{name}");
        qform_only(name, &l);
        let (mean, max) = difference(&reference, &images(&l.volume));
        eprintln!("{name} oblique: worst mean {mean:.4}, max {max} (orientation dropped: {dropped_mean:.3})");
        assert!(mean < 0.25 && max <= 24, "{name}: mean {mean}, max {max}");
        assert!(dropped_mean > 10.0 * mean, "{name}: the test tells orientation from none");
    }
}
