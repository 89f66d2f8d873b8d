//! Layer assignment on small mechanisms: the must-have cases of the issue.

use std::path::Path;

use linksmith_make::fabrication::{FabricationOptions, build_files, pylinkage_json};
use linksmith_make::{
    Error, LayerOptions, Layering, Motion, Part, PartKind, collisions, first_manufacturable,
    layer_assignment, verify,
};
use linksmith_mech::Mechanism;

fn data(name: &str) -> Mechanism {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/make")
        .join(name);
    Mechanism::from_path(&path).expect("fixture loads")
}

fn example(name: &str) -> Mechanism {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name);
    Mechanism::from_path(&path).expect("example loads")
}

#[test]
fn a_four_bar_needs_two_layers() {
    let four_bar = data("fourbar.json");
    let layering = layer_assignment(&four_bar, &LayerOptions::default()).unwrap();
    assert_eq!(layering.layers, 2);
    assert!(layering.optimal);
    assert!(!layering.greedy_fallback);
    // Crank and coupler share a joint, so do coupler and rocker.
    assert_ne!(layering.link_layers[0], layering.link_layers[1]);
    assert_ne!(layering.link_layers[1], layering.link_layers[2]);
    assert!(verify(&four_bar, &layering, 200).is_empty());
}

#[test]
fn the_checker_rejects_a_hand_made_colliding_assignment() {
    let jansen = example("jansen.json");
    let valid = layer_assignment(&jansen, &LayerOptions::default()).unwrap();
    assert!(verify(&jansen, &valid, 200).is_empty());
    // Everything on one layer: links that share joints overlap at their pins.
    let flat = Layering::from_link_layers(&jansen, &vec![0; jansen.edges().len()]);
    let violations = verify(&jansen, &flat, 200);
    assert!(
        violations.iter().any(|v| v.contains("share a joint")),
        "{violations:?}"
    );

    // Crank and rocker of the crossed four-bar cross: the analysis sees it, the MILP puts
    // them apart, and a hand-made assignment with both on one layer is rejected.
    let crossed = data("crossed.json");
    let report = collisions(&crossed, &LayerOptions::default()).unwrap();
    assert!(
        report.contacts.iter().any(|c| c.parts == [0, 2]
            && matches!(c.cause, linksmith_make::ContactCause::Intersect { .. }))
    );
    let layering = layer_assignment(&crossed, &LayerOptions::default()).unwrap();
    assert_eq!(layering.layers, 3);
    assert!(verify(&crossed, &layering, 200).is_empty());
    let hand_made = Layering::from_link_layers(&crossed, &[0, 1, 0]);
    let violations = verify(&crossed, &hand_made, 200);
    assert_eq!(violations.len(), 1, "{violations:?}");
    assert!(
        violations[0].contains("links (0, 1) and (2, 3) meet on layer 0"),
        "{violations:?}"
    );
}

#[test]
fn the_checker_rejects_a_pin_passing_through_a_link() {
    // The pin cluster fixture: joint 4 sits within 0.004 of joints 1 and 3.
    let mechanism = data("unmanufacturable.json");
    let layers: Vec<usize> = (0..mechanism.edges().len()).collect();
    let layering = Layering::from_link_layers(&mechanism, &layers);
    let tolerance = 0.01;
    let violations = linksmith_make::verify_with_tolerance(&mechanism, &layering, 50, tolerance);
    assert!(
        violations.iter().any(|v| v.contains("passes over pin")),
        "{violations:?}"
    );
}

/// Every link a bar of its own (the layering before plates).
fn bars_only() -> LayerOptions {
    LayerOptions {
        plates: false,
        ..LayerOptions::default()
    }
}

#[test]
fn a_mechanism_built_to_be_unmanufacturable_is_reported() {
    // Three pins within 0.005 mm of each other on 10 mm links: as bars, each passes over a
    // link of another, and no stacking order clears them all.
    let mechanism = data("unmanufacturable.json");
    match layer_assignment(&mechanism, &bars_only()) {
        Err(Error::NotManufacturable { conflict }) => {
            assert!(conflict.contains("pin of joint"), "{conflict}");
            assert!(conflict.contains("cannot all be cleared"), "{conflict}");
            let message = Error::NotManufacturable { conflict }.to_string();
            assert!(message.starts_with("not manufacturable with conventional pins"));
        }
        other => panic!("expected NotManufacturable, got {other:?}"),
    }
}

#[test]
fn synthesis_takes_the_best_candidate_that_can_be_built() {
    let bad = data("unmanufacturable.json");
    let good = data("fourbar.json");
    let (index, layering) = first_manufacturable([&bad, &good, &bad], &bars_only()).unwrap();
    assert_eq!(index, 1);
    assert_eq!(layering.layers, 2);
    assert!(first_manufacturable([&bad], &bars_only()).is_none());
}

#[test]
fn plates_make_the_three_pin_cluster_layerable() {
    // The three pins in one spot are the corners of one rigid triangle (links 1-3, 1-4,
    // 3-4): as one plate no pin passes over another part's material, so it stacks in 3
    // layers, and the replay check agrees.
    let mechanism = data("unmanufacturable.json");
    let layering = layer_assignment(&mechanism, &LayerOptions::default()).unwrap();
    assert_eq!(layering.layers, 3);
    assert_eq!(layering.plate_count(), 3);
    let cluster = layering
        .parts
        .iter()
        .find(|p| p.joints == [1, 3, 4])
        .expect("the triangle 1-3-4 is a plate");
    assert_eq!(cluster.kind, PartKind::Plate);
    assert_eq!(cluster.links, [2, 3, 4]);
    assert!(verify(&mechanism, &layering, 200).is_empty());
    // Its three links share one layer: judged as bars, that is a collision.
    let as_bars = Layering::from_link_layers(&mechanism, &layering.link_layers);
    assert!(
        verify(&mechanism, &as_bars, 200)
            .iter()
            .any(|v| v.contains("share a joint")),
    );
}

#[test]
fn the_jansen_triangles_become_plates() {
    // The leg's two rigid triangles are plates: fewer layers, still valid.
    let jansen = example("jansen.json");
    let layering = layer_assignment(&jansen, &LayerOptions::default()).unwrap();
    assert_eq!(layering.plate_count(), 2);
    assert!(verify(&jansen, &layering, 200).is_empty());
    let bars = layer_assignment(&jansen, &bars_only()).unwrap();
    assert!(
        layering.layers <= bars.layers,
        "{} > {}",
        layering.layers,
        bars.layers
    );
    let report = collisions(&jansen, &LayerOptions::default()).unwrap();
    for contact in &report.contacts {
        let [a, b] = contact.parts;
        assert!(report.parts[a].links[0] < report.parts[b].links[0]);
    }
    // Every part of the report is in the layering, each on one layer.
    assert_eq!(report.parts, layering.parts);
    for (p, part) in layering.parts.iter().enumerate() {
        for &e in &part.links {
            assert_eq!(layering.link_layers[e], layering.part_layer(p));
        }
    }
}

#[test]
fn the_checker_rejects_a_plate_that_is_not_rigid() {
    // Claim the four-bar's three links are one plate: they move relative to each other.
    let four_bar = data("fourbar.json");
    let plate = Part {
        kind: PartKind::Plate,
        links: vec![0, 1, 2],
        joints: vec![0, 1, 2, 3],
        outline: vec![0, 1, 3, 2],
    };
    let layering = Layering::from_part_layers(&four_bar, vec![plate], &[0]);
    let violations = verify(&four_bar, &layering, 50);
    assert!(
        violations.iter().any(|v| v.contains("is not rigid")),
        "{violations:?}"
    );
}

#[test]
fn max_layers_rejects_mechanisms_that_need_more() {
    let jansen = example("jansen.json");
    let options = LayerOptions {
        max_layers: Some(2),
        ..LayerOptions::default()
    };
    assert!(matches!(
        layer_assignment(&jansen, &options),
        Err(Error::TooManyLayers { max_layers: 2, .. })
    ));
}

#[test]
fn a_locking_mechanism_is_an_error() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/mechanisms/locking-fourbar.json");
    let mechanism = Mechanism::from_path(&path).unwrap();
    assert!(matches!(
        layer_assignment(&mechanism, &LayerOptions::default()),
        Err(Error::Locks { .. })
    ));
}

#[test]
fn clearance_scales_with_the_mechanism() {
    let four_bar = data("fourbar.json");
    let big = four_bar
        .with_positions(
            four_bar
                .positions()
                .iter()
                .map(|p| [p[0] * 1000.0, p[1] * 1000.0])
                .collect(),
        )
        .unwrap();
    let small = collisions(&four_bar, &LayerOptions::default()).unwrap();
    let large = collisions(&big, &LayerOptions::default()).unwrap();
    assert!((large.clearance / small.clearance - 1000.0).abs() < 1e-6);
    assert_eq!(small.contacts, large.contacts);
}

#[test]
fn build_files_are_complete_and_self_contained() {
    let jansen = example("jansen.json");
    let layering = layer_assignment(&jansen, &LayerOptions::default()).unwrap();
    let motion = Motion::replay(&jansen, 200).unwrap();
    let files = build_files(&jansen, &layering, &motion, &FabricationOptions::default()).unwrap();
    let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
    for expected in [
        "layers.txt",
        "layers.json",
        "assembly.html",
        "pylinkage.json",
    ] {
        assert!(names.contains(&expected), "{names:?}");
    }
    for layer in 0..layering.layers {
        let svg = files
            .iter()
            .find(|f| f.name == format!("layer-{layer}.svg"))
            .unwrap();
        // One outline per part on the layer, one hole per joint of each.
        let holes: usize = (0..layering.parts.len())
            .filter(|&p| layering.part_layer(p) == layer)
            .map(|p| layering.parts[p].joints.len())
            .sum();
        assert!(holes > 0);
        assert_eq!(svg.contents.matches("<circle").count(), holes);
        assert!(svg.contents.contains("mm\""));
        let dxf = files
            .iter()
            .find(|f| f.name == format!("layer-{layer}.dxf"))
            .unwrap();
        assert_eq!(dxf.contents.matches("\nCIRCLE\n").count(), holes);
        assert!(dxf.contents.ends_with("EOF\n"));
    }
    let html = &files
        .iter()
        .find(|f| f.name == "assembly.html")
        .unwrap()
        .contents;
    assert!(
        !html.contains("http://") || !html.contains("<script src"),
        "no external scripts"
    );
    assert!(!html.contains("<script src"));
    let table: serde_json::Value = serde_json::from_str(
        &files
            .iter()
            .find(|f| f.name == "layers.json")
            .unwrap()
            .contents,
    )
    .unwrap();
    assert_eq!(table["layers"], layering.layers);
}

#[test]
fn pylinkage_export_has_one_driver_and_a_ground_link() {
    let jansen = example("jansen.json");
    let motion = Motion::replay(&jansen, 50).unwrap();
    let value = pylinkage_json(&jansen, &motion);
    let links = value["links"].as_array().unwrap();
    assert_eq!(links.iter().filter(|l| l["type"] == "driver").count(), 1);
    assert_eq!(links.iter().filter(|l| l["type"] == "ground").count(), 1);
    assert_eq!(links.len(), jansen.edges().len() + 1);
    assert_eq!(
        value["joints"].as_array().unwrap().len(),
        jansen.joint_count()
    );
}
