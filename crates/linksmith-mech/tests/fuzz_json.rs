//! Fuzz-style property tests of the mechanism JSON reader ([`Mechanism::from_json_str`]).
//!
//! Whatever the text, the reader returns: an error with a message naming the source (and,
//! for JSON that does not parse, the line and column), or a mechanism that passes the
//! crate's own validation. An `Ok` is checked here against the contract independently of
//! that validation: 1 to [`MAX_JOINTS`] joints, one ground flag each, finite coordinates
//! within +-1e100, links between distinct existing joints with no duplicates, the crank a
//! link from a ground pivot to a free tip, the target an existing free joint; and it must
//! survive a round trip through its own JSON.
//!
//! Inputs: arbitrary JSON values; objects with the contract's fields present or missing,
//! each of the right or a wrong type; valid mechanisms mutated (field values replaced,
//! indices out of range, negative or past `usize`, duplicate links, self-loops, a crank
//! that is not a link, a target out of range, huge or tiny coordinates, fields removed, the
//! text edited); and a 10k-joint mechanism.
//!
//! `FUZZ_CASES=20000 cargo test -p linksmith-mech --test fuzz_json` runs each property on
//! that many cases instead.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use linksmith_mech::{Error, MAX_JOINTS, Mechanism};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use serde_json::{Map, Value, json};

const FOUR_BAR: &str = r#"{"positions": [[0,0],[0,1],[3,0],[3,2]], "ground": [true,false,true,false],
    "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}"#;

/// The workspace's examples: a five-joint four-bar with a coupler point, and Jansen's leg.
const SEEDS: &[&str] = &[
    FOUR_BAR,
    include_str!("../../../examples/fourbar.json"),
    include_str!("../../../examples/jansen.json"),
    r#"{"name": "fb", "units": "mm", "crank_angle_range": [0.5, 2.0], "layers": [0, 1, 0],
        "positions": [[0,0],[0,1],[3,0],[3,2]], "ground": [true,false,true,false],
        "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}"#,
];

// ---------------------------------------------------------------------------------------
// What every outcome must satisfy.

fn check_outcome(outcome: &linksmith_mech::Result<Mechanism>) -> Result<(), TestCaseError> {
    match outcome {
        Ok(m) => check_mechanism(m),
        Err(error) => {
            let message = error.to_string();
            prop_assert!(message.starts_with("fuzz.json: "), "{}", message);
            prop_assert!(message.len() > "fuzz.json: ".len() + 5, "{}", message);
            match error {
                Error::Json { source, .. } => {
                    prop_assert!(source.line() >= 1, "{}", message);
                    prop_assert!(message.contains(" at line "), "{}", message);
                }
                Error::Invalid { error, .. } => {
                    prop_assert!(!error.to_string().is_empty());
                }
                other => prop_assert!(false, "unexpected error kind: {:?}", other),
            }
            Ok(())
        }
    }
}

/// The contract, checked without the crate's validation; then the crate's own validation
/// and a round trip through the mechanism's JSON.
fn check_mechanism(m: &Mechanism) -> Result<(), TestCaseError> {
    let n = m.joint_count();
    prop_assert!((1..=MAX_JOINTS).contains(&n), "{} joints", n);
    prop_assert_eq!(m.positions().len(), n);
    prop_assert_eq!(m.ground().len(), n);
    for p in m.positions() {
        for v in p {
            prop_assert!(v.is_finite() && v.abs() <= 1e100, "coordinate {}", v);
        }
    }
    let mut pairs = HashSet::new();
    for &[i, j] in m.edges() {
        prop_assert!(i < n && j < n, "link {}-{} of {} joints", i, j, n);
        prop_assert_ne!(i, j);
        prop_assert!(
            pairs.insert((i.min(j), i.max(j))),
            "duplicate link {}-{}",
            i,
            j
        );
        prop_assert!(!(m.ground()[i] && m.ground()[j]), "ground link {}-{}", i, j);
    }
    let crank = m.crank();
    prop_assert!(crank.pivot < n && crank.tip < n);
    prop_assert!(m.ground()[crank.pivot] && !m.ground()[crank.tip]);
    prop_assert!(
        pairs.contains(&(crank.pivot.min(crank.tip), crank.pivot.max(crank.tip))),
        "the crank is not a link"
    );
    prop_assert!(m.target() < n && !m.ground()[m.target()]);
    let [start, end] = m.crank_angle_range();
    prop_assert!(start.is_finite() && end.is_finite() && start != end);
    // Every free joint but the crank tip is placed once, from two known joints.
    let free = m.ground().iter().filter(|g| !**g).count();
    prop_assert_eq!(m.solve_order().steps().len(), free - 1);
    prop_assert!(m.crank_radius() > 0.0);
    // The crate's own validation agrees.
    prop_assert!(Mechanism::new(m.spec().clone()).is_ok());
    // Its JSON reads back as the same mechanism.
    let again = Mechanism::from_json_str(&m.to_json_pretty(), "again.json");
    prop_assert!(again.is_ok(), "{:?}", again.err().map(|e| e.to_string()));
    let again = again.unwrap();
    prop_assert_eq!(again.edges(), m.edges());
    prop_assert_eq!(again.ground(), m.ground());
    prop_assert_eq!(again.crank(), m.crank());
    prop_assert_eq!(again.target(), m.target());
    prop_assert_eq!(again.positions(), m.positions());
    Ok(())
}

fn read(text: &str) -> linksmith_mech::Result<Mechanism> {
    Mechanism::from_json_str(text, "fuzz.json")
}

// ---------------------------------------------------------------------------------------
// Inputs.

/// Numbers that break readers, as JSON text: past `u64`, negative, fractional, huge, tiny,
/// signed zero, and a few that are not JSON at all.
const ODD_NUMBERS: &[&str] = &[
    "0",
    "1",
    "2",
    "3",
    "4",
    "5",
    "7",
    "19",
    "20",
    "21",
    "-1",
    "-0",
    "0.0",
    "1.5",
    "3.0",
    "1e2",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999999999",
    "-9223372036854775809",
    "1e100",
    "-1e100",
    "1e101",
    "1e300",
    "-1e300",
    "1e308",
    "1e309",
    "1e400",
    "1e-320",
    "4.9e-324",
    "-0.0",
    "NaN",
    "Infinity",
    "-Infinity",
    "0x10",
    "01",
    "1.",
    ".5",
    "\"1\"",
    "null",
    "true",
    "[]",
    "{}",
];

/// JSON values of every shape, numbers from the odd ones that are valid JSON among them.
fn json_value() -> impl Strategy<Value = Value> {
    let number = prop_oneof![
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        any::<f64>()
            .prop_filter("JSON numbers are finite", |v| v.is_finite())
            .prop_map(Value::from),
        prop::sample::select(ODD_NUMBERS)
            .prop_filter_map("valid JSON", |s| serde_json::from_str::<Value>(s).ok()),
        (0..25u64).prop_map(Value::from),
    ];
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        number,
        "[a-z0-9 é]{0,8}".prop_map(Value::String),
    ];
    leaf.prop_recursive(4, 64, 8, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..8).prop_map(Value::Array),
            prop::collection::vec((field_name(), inner), 0..8)
                .prop_map(|fields| Value::Object(fields.into_iter().collect())),
        ]
    })
}

fn field_name() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => prop::sample::select(&[
            "positions", "ground", "edges", "crank", "target", "name", "units",
            "crank_angle_range", "layers",
        ][..]).prop_map(str::to_string),
        1 => "[a-z_]{0,10}",
    ]
}

/// A small index, one out of range, or one of the odd numbers.
fn index() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => (0..6usize).prop_map(|k| k.to_string()),
        1 => prop::sample::select(ODD_NUMBERS).prop_map(str::to_string),
    ]
}

fn coordinate() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => (-50..50i32).prop_map(|k| k.to_string()),
        2 => (-100.0..100.0f64).prop_map(|v| format!("{v}")),
        1 => prop::sample::select(ODD_NUMBERS).prop_map(str::to_string),
    ]
}

fn list<T: std::fmt::Display>(items: &[T]) -> String {
    let items: Vec<String> = items.iter().map(ToString::to_string).collect();
    format!("[{}]", items.join(","))
}

/// An object with the contract's fields, each missing, of the right shape with plausible
/// or odd contents, or replaced by another value; written as text, so that numbers JSON
/// allows but `usize` and `f64` do not (past 2^64, past 1e308) get through.
fn mechanism_like() -> impl Strategy<Value = String> {
    let positions = prop::collection::vec((coordinate(), coordinate()), 0..8).prop_map(|ps| {
        list(
            &ps.iter()
                .map(|(x, y)| format!("[{x},{y}]"))
                .collect::<Vec<_>>(),
        )
    });
    let ground = prop::collection::vec(any::<bool>(), 0..8).prop_map(|g| list(&g));
    let edges = prop::collection::vec((index(), index()), 0..10).prop_map(|es| {
        list(
            &es.iter()
                .map(|(i, j)| format!("[{i},{j}]"))
                .collect::<Vec<_>>(),
        )
    });
    let crank = (index(), index()).prop_map(|(i, j)| format!("[{i},{j}]"));
    let range = (coordinate(), coordinate()).prop_map(|(a, b)| format!("[{a},{b}]"));
    let field = |value: BoxedStrategy<String>| {
        prop_oneof![
            1 => Just(None),
            6 => value.prop_map(Some),
            1 => json_value().prop_map(|v| Some(v.to_string())),
        ]
    };
    (
        field(positions.boxed()),
        field(ground.boxed()),
        field(edges.boxed()),
        field(crank.boxed()),
        field(index().boxed()),
        field(range.boxed()),
        field("\"[a-z]{0,5}\"".boxed()),
    )
        .prop_map(|(positions, ground, edges, crank, target, range, name)| {
            let fields: Vec<String> = [
                ("positions", positions),
                ("ground", ground),
                ("edges", edges),
                ("crank", crank),
                ("target", target),
                ("crank_angle_range", range),
                ("name", name),
            ]
            .into_iter()
            .filter_map(|(k, v)| v.map(|v| format!("\"{k}\": {v}")))
            .collect();
            format!("{{{}}}", fields.join(", "))
        })
}

/// One edit to a valid mechanism's JSON value.
#[derive(Clone, Debug)]
enum Mutation {
    /// Replace a field by any value.
    Replace(usize, Value),
    Remove(usize),
    /// Set a coordinate (joint, axis) to a number.
    Coordinate(usize, usize, f64),
    /// Add a link between two indices (as JSON numbers: negative and huge ones included).
    AddEdge(Value, Value),
    /// Duplicate a link, reversed or not.
    DuplicateEdge(usize, bool),
    SelfLoop(usize),
    RemoveEdge(usize),
    /// Set `crank[k]` or `target`.
    Crank(usize, Value),
    Target(Value),
    FlipGround(usize),
    /// Add a joint (free or ground) at a position, linked to nothing.
    AddJoint(bool, f64, f64),
    DropJoint,
}

const FIELDS: &[&str] = &[
    "positions",
    "ground",
    "edges",
    "crank",
    "target",
    "name",
    "units",
    "crank_angle_range",
];

fn odd_index() -> impl Strategy<Value = Value> {
    prop_oneof![
        4 => (0..10u64).prop_map(Value::from),
        1 => Just(json!(-1)),
        1 => Just(json!(u64::MAX)),
        1 => Just(json!(1.5)),
        1 => Just(json!(1e20)),
        1 => Just(json!("1")),
        1 => Just(Value::Null),
    ]
}

fn odd_coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        12 => -10.0..10.0f64,
        1 => prop::sample::select(&[
            0.0, -0.0, 1e-320, 5e-324, 1e100, -1e100, 1.0000000000000002e100, 1e101, 1e300,
            -1e300, f64::MAX, 1e15, 1e16,
        ][..]),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let pick = any::<usize>();
    prop_oneof![
        (pick, json_value()).prop_map(|(k, v)| Mutation::Replace(k, v)),
        pick.prop_map(Mutation::Remove),
        (pick, 0..2usize, odd_coordinate()).prop_map(|(j, a, v)| Mutation::Coordinate(j, a, v)),
        (odd_index(), odd_index()).prop_map(|(i, j)| Mutation::AddEdge(i, j)),
        (pick, any::<bool>()).prop_map(|(k, r)| Mutation::DuplicateEdge(k, r)),
        pick.prop_map(Mutation::SelfLoop),
        pick.prop_map(Mutation::RemoveEdge),
        (0..2usize, odd_index()).prop_map(|(k, v)| Mutation::Crank(k, v)),
        odd_index().prop_map(Mutation::Target),
        pick.prop_map(Mutation::FlipGround),
        (any::<bool>(), odd_coordinate(), odd_coordinate())
            .prop_map(|(g, x, y)| Mutation::AddJoint(g, x, y)),
        Just(Mutation::DropJoint),
    ]
}

/// Applies `mutation` where the value still has the shape it needs; otherwise leaves it.
fn mutate(value: &mut Value, mutation: &Mutation) {
    let Some(object) = value.as_object_mut() else {
        return;
    };
    /// `f` on the array at `key`, if there is one.
    fn with<R>(
        object: &mut Map<String, Value>,
        key: &str,
        f: impl FnOnce(&mut Vec<Value>) -> R,
    ) -> Option<R> {
        object.get_mut(key).and_then(Value::as_array_mut).map(f)
    }
    match mutation {
        Mutation::Replace(k, v) => {
            object.insert(FIELDS[k % FIELDS.len()].to_string(), v.clone());
        }
        Mutation::Remove(k) => {
            object.remove(FIELDS[k % FIELDS.len()]);
        }
        Mutation::Coordinate(j, axis, v) => {
            with(object, "positions", |ps| {
                if !ps.is_empty() {
                    let n = ps.len();
                    if let Some(p) = ps[j % n].as_array_mut()
                        && let Some(slot) = p.get_mut(*axis)
                    {
                        *slot = json!(v);
                    }
                }
            });
        }
        Mutation::AddEdge(i, j) => {
            with(object, "edges", |es| es.push(json!([i, j])));
        }
        Mutation::DuplicateEdge(k, reversed) => {
            with(object, "edges", |es| {
                if !es.is_empty() {
                    let mut e = es[k % es.len()].clone();
                    if *reversed && let Some(pair) = e.as_array_mut() {
                        pair.reverse();
                    }
                    es.push(e);
                }
            });
        }
        Mutation::SelfLoop(k) => {
            let k = k % 6;
            with(object, "edges", |es| es.push(json!([k, k])));
        }
        Mutation::RemoveEdge(k) => {
            with(object, "edges", |es| {
                if !es.is_empty() {
                    let n = es.len();
                    es.remove(k % n);
                }
            });
        }
        Mutation::Crank(k, v) => {
            with(object, "crank", |c| {
                if let Some(slot) = c.get_mut(*k) {
                    *slot = v.clone();
                }
            });
        }
        Mutation::Target(v) => {
            object.insert("target".into(), v.clone());
        }
        Mutation::FlipGround(k) => {
            with(object, "ground", |g| {
                if !g.is_empty() {
                    let n = g.len();
                    if let Some(b) = g[k % n].as_bool() {
                        g[k % n] = json!(!b);
                    }
                }
            });
        }
        Mutation::AddJoint(ground, x, y) => {
            with(object, "positions", |ps| ps.push(json!([x, y])));
            with(object, "ground", |g| g.push(json!(ground)));
        }
        Mutation::DropJoint => {
            with(object, "positions", |ps| ps.pop());
            with(object, "ground", |g| g.pop());
        }
    }
}

/// Text edits: numbers replaced by odd ones, characters deleted or inserted.
#[derive(Clone, Debug)]
enum TextEdit {
    ReplaceNumber(usize, &'static str),
    Delete(usize, usize),
    Insert(usize, &'static str),
}

const INSERTS: &[&str] = &[
    ",",
    "[",
    "]",
    "{",
    "}",
    "\"",
    ":",
    "-",
    "0",
    "1",
    " ",
    "\n",
    "\u{feff}",
    "é",
    "null",
    "[0,1]",
    ",[1,1]",
    "\"target\": 0,",
    "\"positions\": [],",
    "\"edges\": [[0,1]],",
];

fn text_edit() -> impl Strategy<Value = TextEdit> {
    let pick = any::<usize>();
    prop_oneof![
        4 => (pick, prop::sample::select(ODD_NUMBERS)).prop_map(|(k, s)| TextEdit::ReplaceNumber(k, s)),
        1 => (pick, 1..6usize).prop_map(|(k, n)| TextEdit::Delete(k, n)),
        2 => (pick, prop::sample::select(INSERTS)).prop_map(|(k, s)| TextEdit::Insert(k, s)),
    ]
}

/// Byte ranges of the JSON numbers in `text`.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut k = 0;
    while k < b.len() {
        if b[k] == b'-' || b[k].is_ascii_digit() {
            let start = k;
            k += 1;
            while k < b.len()
                && (b[k].is_ascii_digit() || matches!(b[k], b'.' | b'e' | b'E' | b'+' | b'-'))
            {
                k += 1;
            }
            if b[start..k].iter().any(u8::is_ascii_digit) {
                spans.push((start, k));
            }
        } else {
            k += 1;
        }
    }
    spans
}

fn apply_text(text: &str, edits: &[TextEdit]) -> String {
    let mut text = text.to_string();
    for edit in edits {
        let cuts: Vec<usize> = text
            .char_indices()
            .map(|(i, _)| i)
            .chain(std::iter::once(text.len()))
            .collect();
        match edit {
            TextEdit::ReplaceNumber(k, s) => {
                let spans = number_spans(&text);
                if !spans.is_empty() {
                    let (a, b) = spans[k % spans.len()];
                    text.replace_range(a..b, s);
                }
            }
            TextEdit::Delete(k, n) => {
                let start = k % cuts.len();
                let end = (start + n).min(cuts.len() - 1);
                text.replace_range(cuts[start]..cuts[end], "");
            }
            TextEdit::Insert(k, s) => text.insert_str(cuts[k % cuts.len()], s),
        }
    }
    text
}

// ---------------------------------------------------------------------------------------
// The properties.

/// `default` cases, or `FUZZ_CASES` from the environment.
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

proptest! {
    #![proptest_config(cases(512))]

    #[test]
    fn arbitrary_text_never_panics(text in any::<String>()) {
        check_outcome(&read(&text))?;
    }

    #[test]
    fn arbitrary_json_values_never_panic(value in json_value()) {
        check_outcome(&read(&value.to_string()))?;
    }

    #[test]
    fn mechanism_shaped_objects(text in mechanism_like()) {
        check_outcome(&read(&text))?;
    }

    #[test]
    fn mutated_mechanisms(
        seed in prop::sample::select(SEEDS),
        mutations in prop::collection::vec(mutation(), 0..5),
    ) {
        let mut value: Value = serde_json::from_str(seed).unwrap();
        for m in &mutations {
            mutate(&mut value, m);
        }
        check_outcome(&read(&value.to_string()))?;
    }

    /// Every joint moved, to anywhere from tiny to huge coordinates: the topology stays
    /// valid, so many of these read, and the numbers are what is checked.
    #[test]
    fn moved_joints(
        seed in prop::sample::select(SEEDS),
        coordinates in prop::collection::vec(odd_coordinate(), 16),
        offset in prop::sample::select(&[0.0, 1e6, -1e12, 1e15, 1e99][..]),
    ) {
        let mut value: Value = serde_json::from_str(seed).unwrap();
        for (k, p) in value["positions"].as_array_mut().unwrap().iter_mut().enumerate() {
            let (x, y) = (coordinates[(2 * k) % 16], coordinates[(2 * k + 1) % 16]);
            *p = json!([x + offset, y]);
        }
        check_outcome(&read(&value.to_string()))?;
    }

    #[test]
    fn mutated_mechanism_text(
        seed in prop::sample::select(SEEDS),
        edits in prop::collection::vec(text_edit(), 1..5),
    ) {
        let text = apply_text(seed, &edits);
        check_outcome(&read(&text))?;
    }
}

// ---------------------------------------------------------------------------------------
// Bounded time, and the contract's cases one by one.

fn four_bar() -> Value {
    serde_json::from_str(FOUR_BAR).unwrap()
}

fn error_of(value: &Value) -> String {
    let e = read(&value.to_string()).unwrap_err().to_string();
    assert!(e.starts_with("fuzz.json: "), "{e}");
    e
}

#[test]
fn ten_thousand_joints_are_refused_quickly() {
    let n = 10_000;
    let mut m = four_bar();
    m["positions"] = json!(
        (0..n)
            .map(|k| [k as f64, (k % 7) as f64])
            .collect::<Vec<_>>()
    );
    m["ground"] = json!((0..n).map(|k| k % 3 == 0).collect::<Vec<_>>());
    m["edges"] = json!((1..n).map(|k| [k - 1, k]).collect::<Vec<_>>());
    let text = m.to_string();
    let start = Instant::now();
    let e = read(&text).unwrap_err().to_string();
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "{:?}",
        start.elapsed()
    );
    assert!(e.contains("10000 joints; at most 20"), "{e}");
    // 100k links between 20 joints: a duplicate is found within the first 191.
    let mut m = four_bar();
    m["positions"] = json!(
        (0..20)
            .map(|k| [k as f64, (k * k) as f64])
            .collect::<Vec<_>>()
    );
    m["ground"] = json!((0..20).map(|k| k == 0).collect::<Vec<_>>());
    m["edges"] = json!(
        (0..100_000)
            .map(|k| [k % 20, (k / 20 + k % 20 + 1) % 20])
            .collect::<Vec<_>>()
    );
    let start = Instant::now();
    let e = error_of(&m);
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "{:?}",
        start.elapsed()
    );
    assert!(e.contains("both connect") || e.contains("to itself"), "{e}");
    // Nesting past serde_json's limit, at the top and in a field kept as it is.
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    let e = read(&deep).unwrap_err().to_string();
    assert!(e.contains("expected struct MechanismJson"), "{e}");
    let deep = FOUR_BAR.replace(
        "\"target\": 3",
        &format!("\"target\": 3, \"layers\": {deep}"),
    );
    let e = read(&deep).unwrap_err().to_string();
    assert!(e.contains("recursion limit exceeded at line 2"), "{e}");
}

#[test]
fn contract_violations_are_named() {
    type Change = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(Change, &str)> = vec![
        (
            Box::new(|m| m["edges"][0][1] = json!(-1)),
            "invalid value: integer `-1`, expected usize",
        ),
        (
            Box::new(|m| m["edges"][0][1] = json!(u64::MAX)),
            "link 0 refers to joint 18446744073709551615",
        ),
        // serde's words for a third element.
        (
            Box::new(|m| m["edges"][0] = json!([0, 1, 2])),
            "trailing characters at line 1",
        ),
        (
            Box::new(|m| m["edges"].as_array_mut().unwrap().push(json!([3, 1]))),
            "links 1 and 3 both connect joints 3 and 1",
        ),
        (
            Box::new(|m| m["edges"].as_array_mut().unwrap().push(json!([2, 2]))),
            "link 3 connects joint 2 to itself",
        ),
        (
            Box::new(|m| m["crank"] = json!([2, 1])),
            "no link between crank pivot 2 and crank tip 1",
        ),
        (
            Box::new(|m| m["crank"] = json!([0, 9])),
            "crank tip refers to joint 9",
        ),
        (
            Box::new(|m| m["crank"] = json!([1, 1])),
            "crank pivot and tip are the same joint (1)",
        ),
        (
            Box::new(|m| m["target"] = json!(4)),
            "target refers to joint 4, but the mechanism has only joints 0..=3",
        ),
        (
            Box::new(|m| m["target"] = json!(2)),
            "target joint 2 is a ground joint",
        ),
        (
            Box::new(|m| m["target"] = json!(3.0)),
            "invalid type: floating point `3.0`, expected usize",
        ),
        (
            Box::new(|m| m["positions"][3][0] = json!(1e101)),
            "joint 3 has coordinate 1e101, beyond +-1e100",
        ),
        (
            Box::new(|m| m["positions"][1][1] = json!(1e-320)),
            "link 0 (0-1) has zero length",
        ),
        (
            Box::new(|m| m["positions"][1] = json!([0])),
            "invalid length 1, expected an array of length 2",
        ),
        (
            Box::new(|m| m["ground"] = json!([true, false, true])),
            "`positions` has 4 entries but `ground` has 3",
        ),
        (
            Box::new(|m| m["ground"][0] = json!(1)),
            "invalid type: integer `1`, expected a boolean",
        ),
        (
            Box::new(|m| {
                m.as_object_mut().unwrap().remove("crank");
            }),
            "missing field `crank`",
        ),
        (
            Box::new(|m| {
                m.as_object_mut().unwrap().remove("positions");
            }),
            "missing field `positions`",
        ),
        (
            Box::new(|m| m["positions"] = json!([])),
            "the mechanism has no joints",
        ),
        (
            Box::new(|m| m["crank_angle_range"] = json!([0.0, 1e308])),
            "covers more than one full turn",
        ),
        (
            Box::new(|m| m["crank_angle_range"] = json!([-1e308, 1e308])),
            "covers more than one full turn",
        ),
        (
            Box::new(|m| m["name"] = json!(5)),
            "invalid type: integer `5`, expected a string",
        ),
    ];
    for (change, expected) in cases {
        let mut m = four_bar();
        change(&mut m);
        let e = error_of(&m);
        assert!(e.contains(expected), "expected {expected:?} in {e}");
    }
    // Not JSON at all: NaN and infinities, numbers past f64, a trailing comma.
    for (text, expected) in [
        (
            FOUR_BAR.replace("[3,2]]", "[3,NaN]]"),
            "expected value at line 1",
        ),
        (
            FOUR_BAR.replace("[3,2]]", "[3,Infinity]]"),
            "expected value at line 1",
        ),
        (
            FOUR_BAR.replace("[3,2]]", "[3,1e400]]"),
            "number out of range at line 1",
        ),
        (
            FOUR_BAR.replace("\"target\": 3", "\"target\": 3,"),
            "trailing comma at line 2",
        ),
        // Past usize, as written.
        (
            FOUR_BAR.replace("[2,3]]", "[2,18446744073709551616]]"),
            "expected usize at line 2",
        ),
        (
            FOUR_BAR.replace("\"target\": 3", "\"target\": 99999999999999999999999"),
            "expected usize at line 2",
        ),
    ] {
        let e = read(&text).unwrap_err().to_string();
        assert!(e.contains(expected), "expected {expected:?} in {e}");
    }
    // A field given twice is an error, not the first or last one silently.
    let twice = FOUR_BAR.replace("\"target\": 3", "\"target\": 3, \"target\": 1");
    let e = read(&twice).unwrap_err().to_string();
    assert!(e.contains("duplicate field `target`"), "{e}");
}

/// Was: a hang, reading `/dev/zero` without end.
#[cfg(unix)]
#[test]
fn endless_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("zero.json");
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    let start = Instant::now();
    let e = Mechanism::from_path(&link).unwrap_err().to_string();
    assert!(
        start.elapsed() < Duration::from_secs(20),
        "{:?}",
        start.elapsed()
    );
    assert!(
        e.ends_with("zero.json: over 64 MiB, too large for a mechanism file"),
        "{e}"
    );
    // Not UTF-8: said so, with the file.
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, b"{\"positions\": \xff}").unwrap();
    let e = Mechanism::from_path(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.json: not UTF-8 text"), "{e}");
    // Arbitrary bytes through the file reader.
    for bytes in [&b""[..], b"\0\0", b"[1,2]", FOUR_BAR.as_bytes()] {
        std::fs::write(&bad, bytes).unwrap();
        let outcome = Mechanism::from_path(&bad);
        assert!(
            outcome.is_ok() == (bytes == FOUR_BAR.as_bytes()),
            "{:?}",
            outcome.err()
        );
    }
}
