//! Every real volume of `../shared/data` through the parsers and both pipelines.

use voxcast_core::{OrbitCamera, Pipeline, Preset, RenderSettings, render};
use voxcast_tests::{REAL_VOLUMES, data_or_skip, load};

#[test]
fn every_real_volume_renders_with_both_pipelines_and_they_agree() {
    let Some(dir) = data_or_skip("voxcast-tests every_real_volume_renders_with_both_pipelines_and_they_agree") else {
        return;
    };
    let tf = Preset::CtSkin.transfer_function();
    let cam = OrbitCamera { zoom: 1.4, ..OrbitCamera::default() };
    for (folder, file) in REAL_VOLUMES {
        let loaded = load(&dir.join(folder).join(file)).unwrap();
        let volume = &loaded.volume;
        let s = RenderSettings { width: 64, height: 64, ..RenderSettings::default() };
        let levoy = render(volume, &tf, &cam, &RenderSettings { pipeline: Pipeline::Levoy, ..s }).unwrap();
        let fused = render(volume, &tf, &cam, &RenderSettings { pipeline: Pipeline::Fused, ..s }).unwrap();
        for frame in [&levoy, &fused] {
            assert!(frame.stats.samples_composited > 0, "{folder}: something visible");
            assert!(frame.image.rgba.chunks(4).filter(|p| p[0] > 8).count() > 64, "{folder}: the volume shows");
            assert_eq!(frame.stats.samples, frame.stats.samples_skipped + frame.stats.samples_composited);
        }
        let (mean, _) = levoy.image.difference(&fused.image);
        assert!(mean < 12.0, "{folder}: pipelines differ by {mean} per channel");
        println!("{folder}: {:?} {:?}, Levoy vs fused mean difference {mean:.2}", volume.dims(), volume.value_range());
    }
}
