//! DICOM series: the first byte says how many files (1 to 4) the rest is cut into, evenly; the
//! set is listed and the default series loaded (element walk, sequences, fragments, RLE, JPEG,
//! deflate, series geometry). A zip of files (`unzip_files`) is tried on the whole input too.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((&n, rest)) = data.split_first() else { return };
    let n = usize::from(n % 4) + 1;
    let chunk = rest.len().div_ceil(n).max(1);
    let files: Vec<(String, &[u8])> = rest.chunks(chunk).enumerate().map(|(i, c)| (format!("f{i}.dcm"), c)).collect();
    let limits = voxcast_formats::Limits::with_max_bytes(64 << 20);
    let _ = voxcast_formats::list_dicom_series(&files, &limits);
    let _ = voxcast_formats::parse_dicom_series_with(&files, None, &limits);
    if let Ok(unzipped) = voxcast_formats::unzip_files(rest, &limits) {
        let _ = voxcast_formats::parse_dicom_series_with(&unzipped, None, &limits);
    }
});
