//! The shipped model is the fitted one: `quality::MODEL` (generated into `core/src/quality_fit.rs`)
//! against the committed record of its fit, `docs/accuracy/fit.json`.

use std::borrow::Cow;
use voxcast_accuracy::shipped::{self, FitRecord};
use voxcast_core::quality::{MODEL, MethodModel, Model};

#[test]
fn the_committed_constants_are_the_committed_fit() {
    let record = FitRecord::committed().unwrap();
    assert_eq!(
        record.model,
        MODEL,
        "core/src/quality_fit.rs and docs/accuracy/fit.json disagree: refit with `{}`",
        shipped::COMMAND
    );
    // The Rust is what the record generates, byte for byte: nobody edited either by hand.
    let rust = std::fs::read_to_string(shipped::repo_root().join(shipped::RUST_PATH)).unwrap();
    assert!(rust == record.to_rust(), "{} is not what {} generates: refit", shipped::RUST_PATH, shipped::JSON_PATH);
    let every: Vec<_> = MODEL.methods.iter().map(|m| m.reconstruction).collect();
    assert_eq!(every, voxcast_core::Reconstruction::ALL.to_vec(), "every reconstruction has a fitted model");
}

#[test]
fn a_record_survives_json_and_rounds_as_the_rust_prints() {
    let raw = Model {
        ln_b: -4.642_049_9,
        q: 1.812_66,
        min_step: 0.1,
        max_step: 2.0,
        methods: Cow::Owned(vec![MethodModel {
            reconstruction: voxcast_core::Reconstruction::CatmullRom,
            shading: 0.063_534_9,
            position: 0.005_951,
            margin_db: 4.544,
            cost: 4.975,
            leaps: true,
        }]),
    };
    let provenance = FitRecord::committed().unwrap().provenance;
    let record = FitRecord::rounded(&raw, provenance);
    let m = &record.model;
    assert_eq!((m.ln_b, m.q), (-4.6420, 1.8127));
    let c = m.methods[0];
    assert_eq!((c.shading, c.position, c.margin_db), (0.06353, 0.00595, 4.54));
    // 4.975 is 4.97499.. in binary: it rounds down, as the printed Rust does.
    assert_eq!(c.cost, 4.97);
    assert_eq!(FitRecord::from_json(&record.to_json()).unwrap(), record);
    assert!(record.to_rust().contains("            reconstruction: Reconstruction::CatmullRom,\n"));
    assert!(FitRecord::from_json("{}").unwrap_err().to_string().contains("/model/methods"));
}
