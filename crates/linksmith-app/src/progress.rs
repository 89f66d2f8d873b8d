//! Progress events of long work (atlas building, index building, synthesis), emitted by the
//! library and drawn by the caller.

/// One progress event.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// A stage started with `total` units of work (the previous stage, if any, is over).
    Stage { name: String, total: usize },
    /// `n` more units of the current stage are done.
    Advance(usize),
    /// Something the user should know that is not an error ("building the default atlas
    /// once", "using the exact retriever").
    Note(String),
}
