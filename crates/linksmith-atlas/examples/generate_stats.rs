//! Generates an atlas and prints its summary as JSON:
//! `cargo run --release -p linksmith-atlas --example generate_stats -- COUNT DIR [JOINT_MIN JOINT_MAX]`.

use std::sync::atomic::AtomicBool;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let count: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(20_000);
    let dir = std::path::PathBuf::from(args.get(2).cloned().unwrap_or("/tmp/atlas-stats".into()));
    let lo: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(8);
    let hi: usize = args.get(4).and_then(|a| a.parse().ok()).unwrap_or(20);
    let options = linksmith_atlas::GenerateOptions {
        count,
        joints: lo..=hi,
        deduplicate: std::env::var_os("NO_DEDUP").is_none(),
        ..Default::default()
    };
    let summary =
        linksmith_atlas::generate(&dir, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
    println!("{}", serde_json::to_string_pretty(&summary).unwrap());
}
