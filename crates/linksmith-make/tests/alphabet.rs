//! The published LInK alphabet solutions: our layer count beside the reference's
//! `max(layers_z) + 1` (Gurobi, 20 s limit), with every link a bar (as LInK does) and with
//! rigid groups cut as plates, every layering checked by the replay checker. Run with
//! `--nocapture` for the table and the totals.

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

/// Total layers over the 26 letters with bars only, measured with the 2 s limit below in a
/// release build before plates existed; plates must need fewer in total.
const BARS_ONLY_TOTAL: usize = 293;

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
    let (mut total_bars, mut total_plates, mut total_reference) = (0, 0, 0);
    println!("letter links reference bars plates parts lower optimal fallback verified seconds");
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
        let bars_options = LayerOptions {
            plates: false,
            ..opts.clone()
        };
        let (bars, layering) = match (
            layer_assignment(&mech, &bars_options),
            layer_assignment(&mech, &opts),
        ) {
            (Ok(bars), Ok(layering)) => (bars, layering),
            (Err(error), _) | (_, Err(error)) => {
                failures.push(format!("{letter}: {error}"));
                continue;
            }
        };
        for checked in [&bars, &layering] {
            let violations = verify(&mech, checked, 200);
            if !violations.is_empty() {
                failures.push(format!("{letter}: invalid layering: {violations:?}"));
            }
        }
        let verified = failures
            .iter()
            .all(|f| !f.starts_with(&format!("{letter}:")));
        times.push(layering.seconds);
        total_bars += bars.layers;
        total_plates += layering.layers;
        total_reference += reference;
        println!(
            "{letter} {:>3} {:>3} {:>3} {:>3} {:>2}p{:<2} {:>3} {:>5} {:>5} {:>5} {:.3}{}",
            mech.edges().len(),
            reference,
            bars.layers,
            layering.layers,
            layering.parts.len(),
            layering.plate_count(),
            layering.lower_bound,
            layering.optimal,
            layering.greedy_fallback,
            verified,
            layering.seconds,
            if layering.split_plates.is_empty() {
                String::new()
            } else {
                format!(" ({} plates cut as bars)", layering.split_plates.len())
            }
        );
        if let Some(dir) = &dump {
            std::fs::create_dir_all(dir).unwrap();
            std::fs::write(
                dir.join(format!("{letter}.mech.json")),
                mech.to_json_pretty(),
            )
            .unwrap();
            for (suffix, written) in [("bars", &bars), ("plates", &layering)] {
                let out = serde_json::json!({
                    "layers": written.layers,
                    "links": mech.edges().iter().zip(&written.link_layers)
                        .map(|(e, z)| serde_json::json!({"joints": e, "layer": z})).collect::<Vec<_>>(),
                    "pins": written.pins.iter().map(|p| serde_json::json!({"joint": p.joint, "span": p.span})).collect::<Vec<_>>(),
                    "parts": written.parts.iter().enumerate().map(|(p, part)| serde_json::json!({
                        "kind": part.kind, "links": part.links, "joints": part.joints,
                        "layer": written.part_layer(p)})).collect::<Vec<_>>(),
                });
                std::fs::write(
                    dir.join(format!("{letter}.{suffix}.layers.json")),
                    out.to_string(),
                )
                .unwrap();
            }
        }
        if layering.layers > reference {
            failures.push(format!(
                "{letter}: {} layers, reference {reference}",
                layering.layers
            ));
        }
    }
    println!("total layers: reference {total_reference}, bars {total_bars}, plates {total_plates}");
    if failures.is_empty() {
        assert!(
            total_plates < total_bars && total_plates < BARS_ONLY_TOTAL,
            "plates need {total_plates} layers in total, bars {total_bars} \
             ({BARS_ONLY_TOTAL} measured)"
        );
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
