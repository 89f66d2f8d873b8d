//! Errors of the mechanism model. Every message names the joint, link or file at fault.

use std::path::PathBuf;

/// What can be wrong with a mechanism or its file.
// Each variant's message is its documentation.
#[allow(missing_docs)]
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{source_name}: invalid mechanism JSON: {source}")]
    Json {
        source_name: String,
        source: serde_json::Error,
    },
    #[error("{source_name}: {message}")]
    Arrays {
        source_name: String,
        message: String,
    },
    #[error("{source_name}: {error}")]
    Invalid {
        source_name: String,
        #[source]
        error: Box<Error>,
    },
    #[error("the mechanism has no joints")]
    Empty,
    #[error("the mechanism has {count} joints; at most {max} are supported")]
    TooManyJoints { count: usize, max: usize },
    #[error("`positions` has {positions} entries but `ground` has {ground}; they must match")]
    LengthMismatch { positions: usize, ground: usize },
    #[error("joint {joint} has a non-finite coordinate ({value})")]
    NonFinite { joint: usize, value: f64 },
    #[error(
        "joint {joint} has coordinate {value:e}, beyond +-{max:e}: distances between joints would overflow; scale the mechanism down"
    )]
    TooLarge { joint: usize, value: f64, max: f64 },
    #[error(
        "link {link} ({i}-{j}) is {length:.3e} long but joints lie up to {extent:.3e} from the origin: at that distance f64 keeps too few digits of the link's length; move the mechanism near the origin"
    )]
    PrecisionLost {
        link: usize,
        i: usize,
        j: usize,
        length: f64,
        extent: f64,
    },
    #[error("{role} refers to joint {joint}, but the mechanism has only joints 0..={last}")]
    UnknownJoint {
        role: String,
        joint: usize,
        last: usize,
    },
    #[error("link {link} connects joint {joint} to itself")]
    SelfLink { link: usize, joint: usize },
    #[error("links {first} and {second} both connect joints {i} and {j}")]
    DuplicateLink {
        first: usize,
        second: usize,
        i: usize,
        j: usize,
    },
    #[error("link {link} ({i}-{j}) has zero length: both joints are at ({x}, {y})")]
    ZeroLength {
        link: usize,
        i: usize,
        j: usize,
        x: f64,
        y: f64,
    },
    #[error(
        "link {link} ({i}-{j}) joins two ground joints; fixed links belong to the frame, leave them out"
    )]
    GroundLink { link: usize, i: usize, j: usize },
    #[error("joint {joint} has no links")]
    IsolatedJoint { joint: usize },
    #[error("crank pivot and tip are the same joint ({joint})")]
    CrankSameJoint { joint: usize },
    #[error("crank pivot {pivot} is not a ground joint; the crank must turn about a fixed pivot")]
    CrankPivotNotGround { pivot: usize },
    #[error("crank tip {tip} is a ground joint; it must be free to turn")]
    CrankTipGround { tip: usize },
    #[error("there is no link between crank pivot {pivot} and crank tip {tip}")]
    CrankNotLinked { pivot: usize, tip: usize },
    #[error("target joint {target} is a ground joint; it does not move")]
    TargetGround { target: usize },
    #[error(
        "target joint {target} does not move with the crank (it is rigidly attached to the frame)"
    )]
    TargetStatic { target: usize },
    #[error(
        "joint {joint} cannot be solved joint-by-joint from two known neighbours (it has {known} known neighbour(s) when no other joint can be solved); the mechanism has more than one degree of freedom or needs a simultaneous solve{others}"
    )]
    Unsolvable {
        joint: usize,
        known: usize,
        others: String,
    },
    #[error(
        "link {link} ({i}-{j}) over-constrains the mechanism: both ends are already determined, so the mechanism is not one degree of freedom"
    )]
    OverConstrained { link: usize, i: usize, j: usize },
    #[error("joint {joint}: its two solving neighbours {i} and {j} coincide at ({x}, {y})")]
    ParentsCoincide {
        joint: usize,
        i: usize,
        j: usize,
        x: f64,
        y: f64,
    },
    #[error("crank angle range [{start}, {end}] is invalid: {reason}")]
    CrankRange {
        start: f64,
        end: f64,
        reason: String,
    },
}

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
