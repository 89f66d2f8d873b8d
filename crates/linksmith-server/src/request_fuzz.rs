//! Fuzzed request bodies (proptest, structure-aware): arbitrary bytes, arbitrary JSON
//! objects over the job fields with values of every type, and valid bodies with one field
//! mutated, into the job and upload parsers. Properties: never a panic; a refusal is a 400
//! or 413 with a message, naming a field the body has (or none); an accepted job has
//! finite points within the limits and options that pass validation.
//!
//! `FUZZ_CASES=20000 cargo test -p linksmith-server --lib request_fuzz` runs each property
//! on that many cases instead.

use proptest::prelude::*;
use serde_json::{Map, Value, json};

use crate::Preset;
use crate::request::{JOB_FIELDS, MAX_COORDINATE, MAX_POINTS, MIN_POINTS, parse_job, parse_upload};

fn cases(default: u32) -> ProptestConfig {
    let cases = std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default);
    ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(cases)
    }
}

/// Numbers that probe the edges: huge, tiny, negative, fractional, past the limits.
fn edgy_number() -> impl Strategy<Value = Value> {
    prop_oneof![
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        (-1e6f64..1e6).prop_map(|v| json!(v)),
        prop::sample::select(vec![
            0.0, -0.0, 1e-320, 1e100, -1e100, 1.5e100, 1e300, 0.5, 2.5, 60.0, 61.0, 1e19,
        ])
        .prop_map(|v| json!(v)),
    ]
}

fn any_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        edgy_number(),
        ".{0,12}".prop_map(Value::String),
    ];
    leaf.prop_recursive(3, 24, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::btree_map(".{0,6}", inner, 0..4)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// `[[x, y], ...]` with occasional bad entries.
fn points_value() -> impl Strategy<Value = Value> {
    let point = prop_oneof![
        8 => (-10.0f64..10.0, -10.0f64..10.0).prop_map(|(x, y)| json!([x, y])),
        1 => (edgy_number(), edgy_number()).prop_map(|(x, y)| json!([x, y])),
        1 => any_json(),
    ];
    prop_oneof![
        8 => prop::collection::vec(point, 0..60).prop_map(Value::Array),
        1 => any_json(),
    ]
}

fn field_value(field: &'static str) -> BoxedStrategy<Value> {
    match field {
        "points" => points_value().boxed(),
        "preset" => {
            prop_oneof![Just(json!("default")), Just(json!("reference")), any_json()].boxed()
        }
        _ => prop_oneof![
            edgy_number(),
            any_json(),
            any::<bool>().prop_map(Value::Bool)
        ]
        .boxed(),
    }
}

fn job_body() -> impl Strategy<Value = Map<String, Value>> {
    let fields = prop::sample::subsequence(JOB_FIELDS.to_vec(), 0..JOB_FIELDS.len());
    (fields, prop::option::of(".{1,8}"), any::<u64>()).prop_flat_map(|(fields, extra, salt)| {
        let values: Vec<BoxedStrategy<(String, Value)>> = fields
            .into_iter()
            .map(|f| field_value(f).prop_map(move |v| (f.to_string(), v)).boxed())
            .collect();
        (values, Just(extra), Just(salt)).prop_map(|(pairs, extra, salt)| {
            let mut map: Map<String, Value> = pairs.into_iter().collect();
            if let Some(key) = extra.filter(|_| salt % 4 == 0) {
                map.insert(key, json!(1));
            }
            map
        })
    })
}

/// Checks one parse of a job body against the properties.
fn check_job(body: &[u8], map: Option<&Map<String, Value>>) -> Result<(), TestCaseError> {
    match parse_job(body, &Preset::library()) {
        Ok(request) => {
            let points = &request.target.raw;
            prop_assert!((MIN_POINTS..=MAX_POINTS).contains(&points.len()));
            prop_assert!(
                points
                    .iter()
                    .flatten()
                    .all(|v| v.is_finite() && v.abs() <= MAX_COORDINATE)
            );
            prop_assert!(request.options.validate().is_ok());
        }
        Err(invalid) => {
            prop_assert!(matches!(invalid.status, 400 | 413), "{invalid:?}");
            prop_assert!(!invalid.message.trim().is_empty());
            if let (Some(field), Some(map)) = (&invalid.field, map) {
                // A missing `points` is named though absent; every other named field is there.
                prop_assert!(
                    map.contains_key(field) || field == "points",
                    "{invalid:?} names a field the body lacks"
                );
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(cases(256))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        check_job(&bytes, None)?;
        let _ = parse_upload(&bytes);
    }

    #[test]
    fn arbitrary_job_objects_are_refused_by_field_or_accepted_sound(map in job_body()) {
        let body = Value::Object(map.clone()).to_string();
        check_job(body.as_bytes(), Some(&map))?;
    }

    #[test]
    fn arbitrary_json_values_are_refused_cleanly(value in any_json()) {
        check_job(value.to_string().as_bytes(), value.as_object())?;
    }

    #[test]
    fn a_valid_body_with_one_field_mutated(field in prop::sample::select(JOB_FIELDS.to_vec()),
                                           value in any_json(), n in 3usize..80) {
        let circle: Vec<Value> = (0..n)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / n as f64;
                json!([t.cos(), 0.5 * t.sin()])
            })
            .collect();
        let mut map = Map::new();
        map.insert("points".into(), Value::Array(circle));
        map.insert("max_joints".into(), json!(8));
        let base = Value::Object(map.clone()).to_string();
        prop_assert!(parse_job(base.as_bytes(), &Preset::library()).is_ok());
        map.insert(field.to_string(), value);
        let body = Value::Object(map.clone()).to_string();
        check_job(body.as_bytes(), Some(&map))?;
    }

    #[test]
    fn uploads_never_panic(name in ".{0,16}", text in ".{0,300}",
                           format in prop::option::of(prop::sample::select(vec!["csv", "json", "svg", "bmp"]))) {
        let mut body = json!({"name": name, "text": text});
        if let Some(format) = format {
            body["format"] = json!(format);
        }
        match parse_upload(body.to_string().as_bytes()) {
            Ok(parsed) => prop_assert!(parsed.points.iter().flatten().all(|v| v.is_finite())),
            Err(invalid) => prop_assert!(!invalid.message.trim().is_empty()),
        }
    }
}
