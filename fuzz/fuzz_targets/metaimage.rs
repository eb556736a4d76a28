//! MetaImage `.mha`/`.mhd`: a named data file is the input itself.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = voxcast_formats::parse_metaimage(data, |_: &str| Ok::<_, String>(data.to_vec()));
});
