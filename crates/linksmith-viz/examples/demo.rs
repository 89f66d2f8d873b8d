//! Writes the demo pictures into a folder: `report-demo.html` (a synthesis report),
//! `eval-demo.html` (an evaluation report) and, given a mechanism file, its animation.
//!
//! ```sh
//! cargo run -p linksmith-viz --example demo -- OUT_DIR [MECHANISM.json]
//! ```
//!
//! The data are synthetic ([`linksmith_viz::demo`]); `scripts/screenshot.sh` uses this.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args_os().skip(1);
    let dir = PathBuf::from(args.next().ok_or("usage: demo OUT_DIR [MECHANISM.json]")?);
    std::fs::create_dir_all(&dir)?;
    let report = linksmith_viz::demo::synthesis_report();
    std::fs::write(
        dir.join("report-demo.html"),
        linksmith_viz::render_synthesis_report(&report),
    )?;
    let eval = linksmith_viz::demo::eval_report();
    std::fs::write(
        dir.join("eval-demo.html"),
        linksmith_viz::render_eval_report(&eval),
    )?;
    if let Some(path) = args.next() {
        let mechanism = linksmith_mech::Mechanism::from_path(std::path::Path::new(&path))?;
        let angles = linksmith_viz::animation_angles(mechanism.crank_angle_range(), 96);
        let (paths, _) = linksmith_viz::simulate_frames(&mechanism, &angles);
        let options = linksmith_viz::AnimationOptions {
            title: mechanism.name().map(str::to_string),
            ..Default::default()
        };
        std::fs::write(
            dir.join("animation.svg"),
            linksmith_viz::animated_svg(&mechanism, &paths, &options)?,
        )?;
        let gif = linksmith_viz::animated_gif(
            &mechanism,
            &paths,
            &linksmith_viz::GifOptions {
                animation: options,
                frames: 48,
                delay_centiseconds: 8,
                ..Default::default()
            },
        )?;
        std::fs::write(dir.join("animation.gif"), gif)?;
    }
    eprintln!("wrote the demo pictures to {}", dir.display());
    Ok(())
}
