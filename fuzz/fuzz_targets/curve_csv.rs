//! `linksmith_curve::parse_csv` on arbitrary text: an error is fine, a panic is a bug.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(points) = linksmith_curve::parse_csv(text, "fuzz") {
            assert!(points.iter().flatten().all(|v| v.is_finite()), "non-finite point accepted");
        }
    }
});
