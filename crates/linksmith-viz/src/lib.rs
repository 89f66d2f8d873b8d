//! Pictures of mechanisms for LinkSmith: static and animated SVG, PNG and GIF export,
//! plot primitives and self-contained HTML reports.
//!
//! * [`mechanism_svg`]: a linkage at one crank angle with its joints' paths (static SVG).
//! * [`animated_svg`]: the linkage turning through its frames, the traced path drawn
//!   progressively, an optional target overlaid (SMIL, no script); [`frame_svg`] is one
//!   frame of it. [`animation_paths`] (or [`animation_angles`] and [`simulate_frames`])
//!   prepares the frames.
//! * [`render_png`] rasterises any SVG (resvg); [`animated_gif`] encodes the animation.
//!   Raster output has no text: resvg is built without fonts.
//! * [`line_plot`] and [`curve_grid`]: plots as SVG strings; [`mechanism_grid_svg`] a grid of
//!   small mechanisms with their paths (atlas samples); [`preprocessing_svg`] a target as
//!   read, resampled and smoothed.
//! * [`report`]: [`render_synthesis_report`] and [`render_eval_report`], one HTML file each,
//!   from the plain data structs [`SynthesisReport`] and [`EvalReport`].
//! * [`demo`]: synthetic data for trying the renderers.
//!
//! ```
//! use linksmith_viz::{AnimationOptions, animated_svg, animation_angles, simulate_frames};
//! let mechanism = linksmith_viz::demo::fourbar([20.0, 45.0]);
//! let angles = animation_angles(mechanism.crank_angle_range(), 24);
//! let (paths, lock) = simulate_frames(&mechanism, &angles);
//! assert!(lock.is_none());
//! let svg = animated_svg(&mechanism, &paths, &AnimationOptions::default()).unwrap();
//! assert!(svg.contains("<animate"));
//! ```
//!
//! Coordinates are the mechanism's own; pictures flip y so that +y points up, as in the
//! mechanism files and target curves.

#![deny(missing_docs)]

mod animate;
pub mod demo;
mod error;
mod fmt;
mod grid;
mod plot;
mod preprocessing;
mod raster;
pub mod report;
mod still;

pub use animate::{
    AnimationOptions, animated_svg, animation_angles, animation_paths, frame_svg, simulate_frames,
};
pub use error::{Error, Result};
pub use fmt::significant;
pub use grid::{MechanismCell, mechanism_grid_svg};
pub use plot::{CurveStyle, GridCell, GridOptions, LinePlotOptions, curve_grid, line_plot};
pub use preprocessing::preprocessing_svg;
pub use raster::{GifOptions, MAX_SIDE, animated_gif, render_png};
pub use report::{
    CandidateView, EvalGridCell, EvalReport, EvalRow, JointSweepPoint, SolutionView,
    SynthesisReport, render_eval_report, render_synthesis_report,
};
pub use still::{DrawOptions, mechanism_svg};

#[cfg(test)]
mod test_support {
    use linksmith_mech::Mechanism;

    pub fn fourbar() -> Mechanism {
        crate::demo::fourbar([20.0, 45.0])
    }

    pub fn demo_synthesis_report() -> crate::SynthesisReport {
        let mut report = crate::demo::synthesis_report();
        report.animation_frames = 24;
        report
    }

    pub fn demo_eval_report() -> crate::EvalReport {
        crate::demo::eval_report()
    }
}
