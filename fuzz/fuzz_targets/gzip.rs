//! gzip framing (members, trailers, CRCs, bombs) behind every parser that inflates: the input is
//! the compressed stream, after a fixed small header for NRRD and MetaImage, as a .nii.gz, and
//! as a .raw.gz of a fixed layout.
#![no_main]
use voxcast_formats::{NoDataFiles, RawSpec, ScalarType, parse_metaimage, parse_nifti, parse_nrrd, parse_raw};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = parse_nifti(data);
    let _ = parse_raw(data, &RawSpec::new([4, 4, 4], ScalarType::U16));
    let mut nrrd = b"NRRD0004\ntype: short\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: gzip\n\n".to_vec();
    nrrd.extend_from_slice(data);
    let _ = parse_nrrd(&nrrd, NoDataFiles);
    let mut mha =
        b"NDims = 3\nDimSize = 4 4 4\nElementType = MET_FLOAT\nCompressedData = True\nElementDataFile = LOCAL\n"
            .to_vec();
    mha.extend_from_slice(data);
    let _ = parse_metaimage(&mha, NoDataFiles);
});
