//! The one error type of this crate.

/// What can go wrong when rasterising or encoding a picture.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The SVG text could not be parsed.
    #[error("cannot parse the SVG to rasterise: {0}")]
    Svg(String),
    /// The requested raster size is unusable.
    #[error("cannot rasterise at {width} x {height} pixels (each side must be 1 to {max})")]
    Size {
        /// Requested width in pixels.
        width: u64,
        /// Resulting height in pixels.
        height: u64,
        /// The largest side allowed.
        max: u32,
    },
    /// The trajectories have no frame to draw.
    #[error("nothing to draw: the trajectories have no crank angle")]
    NoFrames,
    /// The trajectories do not belong to the mechanism.
    #[error("the trajectories have {paths} joints but the mechanism has {mechanism}")]
    Mismatch {
        /// Joints in the trajectories.
        paths: usize,
        /// Joints in the mechanism.
        mechanism: usize,
    },
    /// PNG encoding failed.
    #[error("cannot encode the PNG: {0}")]
    Png(String),
    /// GIF encoding failed.
    #[error("cannot encode the GIF: {0}")]
    Gif(#[from] gif::EncodingError),
}

/// This crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
