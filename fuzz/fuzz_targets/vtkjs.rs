//! vtk.js index.json: the input up to the first NUL is the JSON, the rest the array file
//! (offered under the `.gz` name and the plain one, as the parser asks).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let (json, array) = match data.iter().position(|&b| b == 0) {
        Some(i) => (data.get(..i).unwrap_or_default(), data.get(i + 1..).unwrap_or_default()),
        None => (data, &[][..]),
    };
    let _ = voxcast_formats::parse_vtkjs(json, |_: &str| Ok::<_, String>(array.to_vec()));
});
