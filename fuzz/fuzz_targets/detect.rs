//! Format detection and dispatch (as an upload goes): the first byte picks the file name.
#![no_main]
const NAMES: [&str; 16] = [
    "upload",
    "a.nrrd",
    "a.nhdr",
    "a.nii",
    "a.nii.gz",
    "a.mha",
    "a.mhd",
    "a.vtk",
    "v/index.json",
    "a.raw",
    "a_4x4x4_uint16_be.raw",
    "a_2x3x4_f32.raw.gz",
    "a.npy",
    "a.npz",
    "a.gz",
    "x.y.z",
];

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((&first, rest)) = data.split_first() else { return };
    let name = NAMES[usize::from(first) % NAMES.len()];
    let _ = voxcast_formats::detect_format(name, rest);
    let _ = voxcast_formats::detect_and_parse(name, rest, voxcast_formats::NoDataFiles);
});
