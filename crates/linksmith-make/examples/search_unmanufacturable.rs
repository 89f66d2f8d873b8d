use linksmith_kin::random::{RandomOptions, random_mechanism};
use linksmith_make::{Error, LayerOptions, layer_assignment};
use rand::SeedableRng;

fn main() {
    let clearance: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(0.05);
    let joints: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(6);
    for seed in 0..3000u64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let m = random_mechanism(&mut rng, RandomOptions { joints, ..RandomOptions::default() });
        let median = linksmith_make::median_link_length(&m);
        let opts = LayerOptions { clearance: Some(clearance * median), time_limit: std::time::Duration::from_secs(2), ..LayerOptions::default() };
        match layer_assignment(&m, &opts) {
            Err(Error::NotManufacturable { conflict }) => {
                println!("seed {seed}: {conflict}\n{}", m.to_json_pretty());
                return;
            }
            Err(e) => println!("seed {seed}: {e}"),
            Ok(_) => {}
        }
    }
}
