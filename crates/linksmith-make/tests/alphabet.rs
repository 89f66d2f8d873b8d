//! The published LInK alphabet solutions: our layer count beside the reference's
//! `max(layers_z) + 1` (Gurobi, 20 s limit), every layering checked by the replay checker.
//! Run with `--nocapture` for the table.

use std::path::PathBuf;
use std::time::Duration;

use linksmith_make::{LayerOptions, layer_assignment, verify};
use linksmith_mech::Mechanism;

fn fixture() -> Option<serde_json::Value> {
    let path = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/benchmarks"
    ))
    .join("link-alphabet-solutions.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => Some(serde_json::from_str(&text).expect("fixture parses")),
        Err(error) => {
            if std::env::var_os("CI").is_some() {
                panic!("{} is missing in CI: {error}", path.display());
            }
            eprintln!("skipping: {} not found ({error})", path.display());
            None
        }
    }
}

/// The mechanism of one published solution, with its crank-angle range.
fn mechanism(solution: &serde_json::Value) -> Mechanism {
    let mut spec = solution["mechanism"].clone();
    spec["crank_angle_range"] = solution["crank_angle_range"].clone();
    spec["name"] = solution["letter"].clone();
    Mechanism::from_json_str(&spec.to_string(), "alphabet fixture").expect("valid mechanism")
}

#[test]
fn alphabet_layerings_are_valid_and_use_no_more_layers_than_the_reference() {
    let Some(data) = fixture() else { return };
    let solutions = data["solutions"].as_array().expect("solutions");
    // Defaults except a shorter MILP limit; LAYER_CLEARANCE_FRACTION and LAYER_SWEEP=1
    // explore other analyses, LAYER_DUMP_DIR writes mechanism and layering files for
    // `lsref.py layers`.
    let mut options = LayerOptions {
        time_limit: Duration::from_secs(2),
        ..LayerOptions::default()
    };
    let fraction = std::env::var("LAYER_CLEARANCE_FRACTION")
        .ok()
        .and_then(|v| v.parse::<f64>().ok());
    if std::env::var("LAYER_SWEEP").is_ok_and(|v| v == "1") {
        options.sweep = true;
    }
    let dump = std::env::var_os("LAYER_DUMP_DIR").map(PathBuf::from);
    let mut times = Vec::new();
    let mut failures = Vec::new();
    println!("letter links reference ours lower optimal fallback verified seconds");
    for solution in solutions {
        let letter = solution["letter"].as_str().unwrap();
        let mech = mechanism(solution);
        let reference = solution["layers_z"]
            .as_array()
            .unwrap()
            .iter()
            .map(|z| z.as_u64().unwrap() as usize)
            .max()
            .unwrap()
            + 1;
        let mut opts = options.clone();
        if let Some(f) = fraction {
            opts.clearance = Some(f * linksmith_make::median_link_length(&mech));
        }
        let layering = match layer_assignment(&mech, &opts) {
            Ok(layering) => layering,
            Err(error) => {
                failures.push(format!("{letter}: {error}"));
                continue;
            }
        };
        let violations = verify(&mech, &layering, 200);
        times.push(layering.seconds);
        println!(
            "{letter} {:>3} {:>3} {:>3} {:>3} {:>5} {:>5} {:>5} {:.3}",
            mech.edges().len(),
            reference,
            layering.layers,
            layering.lower_bound,
            layering.optimal,
            layering.greedy_fallback,
            violations.is_empty(),
            layering.seconds
        );
        if let Some(dir) = &dump {
            std::fs::create_dir_all(dir).unwrap();
            std::fs::write(
                dir.join(format!("{letter}.mech.json")),
                mech.to_json_pretty(),
            )
            .unwrap();
            let out = serde_json::json!({
                "layers": layering.layers,
                "links": mech.edges().iter().zip(&layering.link_layers)
                    .map(|(e, z)| serde_json::json!({"joints": e, "layer": z})).collect::<Vec<_>>(),
                "pins": layering.pins.iter().map(|p| serde_json::json!({"joint": p.joint, "span": p.span})).collect::<Vec<_>>(),
            });
            std::fs::write(dir.join(format!("{letter}.layers.json")), out.to_string()).unwrap();
        }
        if !violations.is_empty() {
            failures.push(format!("{letter}: invalid layering: {violations:?}"));
        }
        if layering.layers > reference {
            failures.push(format!(
                "{letter}: {} layers, reference {reference}",
                layering.layers
            ));
        }
    }
    times.sort_by(f64::total_cmp);
    if !times.is_empty() {
        println!(
            "solve seconds: median {:.3}, max {:.3}",
            times[times.len() / 2],
            times[times.len() - 1]
        );
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
