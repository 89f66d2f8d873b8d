//! `Mechanism::from_json_str` on arbitrary text: an error is fine, a panic is a bug.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(mechanism) = linksmith_mech::Mechanism::from_json_str(text, "fuzz") {
            // Round trip: what we accept, we must write and read back.
            let again = mechanism.to_json_pretty();
            let _ = linksmith_mech::Mechanism::from_json_str(&again, "fuzz-roundtrip")
                .expect("a validated mechanism's own JSON must parse");
        }
    }
});
