//! The crate's error type: every message names the atlas directory, shard or file and what
//! is wrong with it.

use std::path::PathBuf;

/// Everything that can go wrong generating, importing or opening an atlas.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file or directory could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The directory holds no `manifest.json`.
    #[error(
        "{} is not an atlas: it has no manifest.json (generate one with `linksmith atlas generate --out DIR`)",
        dir.display()
    )]
    NotAnAtlas {
        /// The directory.
        dir: PathBuf,
    },
    /// A generation was started in the directory and did not finish.
    #[error(
        "{}: the atlas generation was interrupted ({written} mechanisms in complete shards); run the same `linksmith atlas generate` command again to resume it",
        dir.display()
    )]
    Incomplete {
        /// The directory.
        dir: PathBuf,
        /// Mechanisms in the shards finished so far.
        written: usize,
    },
    /// The manifest (or the generation state file) is not valid JSON of the expected form.
    #[error("{}: invalid manifest: {message}", path.display())]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The atlas was written in a format version this build does not read.
    #[error(
        "{}: atlas format version {found}, but this build reads versions 1 to {expected}; regenerate the atlas",
        path.display()
    )]
    Version {
        /// The manifest file.
        path: PathBuf,
        /// Version in the manifest.
        found: u32,
        /// Newest version this build reads.
        expected: u32,
    },
    /// A shard file named in the manifest does not exist.
    #[error("{}: shard file is missing (the atlas is incomplete)", path.display())]
    MissingShardFile {
        /// The file.
        path: PathBuf,
    },
    /// A shard file does not have the size its header and the manifest imply.
    #[error(
        "{}: shard file is truncated or oversized: {found} bytes, expected {expected}",
        path.display()
    )]
    ShardSize {
        /// The file.
        path: PathBuf,
        /// Expected size in bytes.
        expected: u64,
        /// Actual size in bytes.
        found: u64,
    },
    /// A shard file's `.npy` header is not the one the manifest implies.
    #[error("{}: corrupt .npy header: {message}", path.display())]
    ShardHeader {
        /// The file.
        path: PathBuf,
        /// What differs.
        message: String,
    },
    /// A shard file's data does not match its recorded checksum.
    #[error(
        "{}: shard data is corrupt: CRC-32 {found:08x}, manifest records {expected:08x}",
        path.display()
    )]
    Checksum {
        /// The file.
        path: PathBuf,
        /// Checksum in the manifest.
        expected: u32,
        /// Checksum of the file's data.
        found: u32,
    },
    /// A stored mechanism does not pass the mechanism model's validation.
    #[error("{}: mechanism {index}: {message}", dir.display())]
    InvalidMechanism {
        /// The atlas directory.
        dir: PathBuf,
        /// Atlas index of the mechanism.
        index: usize,
        /// The validation error.
        message: String,
    },
    /// Generation options out of range.
    #[error("invalid atlas generation options: {0}")]
    Options(String),
    /// The output directory already holds something that is not a resumable generation.
    #[error("{}: {message}", dir.display())]
    OutputExists {
        /// The directory.
        dir: PathBuf,
        /// What is there.
        message: String,
    },
    /// An interrupted generation in the directory used other options.
    #[error(
        "{}: an interrupted generation with other options is there ({message}); use the same options to resume, or another directory",
        dir.display()
    )]
    ResumeMismatch {
        /// The directory.
        dir: PathBuf,
        /// Which option differs.
        message: String,
    },
    /// The caller asked to stop.
    #[error(
        "{}: generation cancelled; {written} mechanisms in complete shards are kept, run the same command again to resume",
        dir.display()
    )]
    Cancelled {
        /// The directory.
        dir: PathBuf,
        /// Mechanisms in complete shards.
        written: usize,
    },
    /// Every new mechanism is a near-duplicate of a stored one: the options cannot give more
    /// distinct curves (e.g. only four-bars, whose target traces a rocker arc).
    #[error(
        "{}: the generator stopped finding new curves after {written} mechanisms ({chunks} chunks in a row gave only near-duplicates); widen --joints or turn off duplicate removal",
        dir.display()
    )]
    Exhausted {
        /// The directory.
        dir: PathBuf,
        /// Mechanisms stored.
        written: usize,
        /// Consecutive chunks without a new mechanism.
        chunks: usize,
    },
    /// LINKS data could not be imported.
    #[error("{}: {message}", path.display())]
    Import {
        /// The file or directory.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Atlas parts that cannot be merged (not parts, of different atlases, overlapping).
    #[error("{}: {message}", path.display())]
    PartMismatch {
        /// The part directory or file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// This platform cannot read the little-endian shard files without copying.
    #[error("atlas shards are little-endian; this platform is big-endian")]
    BigEndian,
}

/// Results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
