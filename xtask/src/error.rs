//! The error type of every fallible operation in `xtask`.
//!
//! Messages never repeat their source; the binary prints the chain of
//! sources below the message.

use std::path::PathBuf;

/// Everything that can go wrong in `xtask`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// `--only` named a target that is not in the registry.
    #[error("unknown reproduction target {id:?} (known targets: {known})")]
    UnknownTarget {
        /// The id given.
        id: String,
        /// The ids of the registry, comma separated.
        known: String,
    },
    /// A target produced a cell id that cannot be used as a file name, or
    /// the same id twice.
    #[error("target {target}: invalid cell id {cell:?}: {reason}")]
    InvalidCellId {
        /// The target's id.
        target: String,
        /// The offending cell id.
        cell: String,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// A cell's computation failed.
    #[error("target {target}, cell {cell}: {message}")]
    Cell {
        /// The target's id.
        target: String,
        /// The cell's id.
        cell: String,
        /// What went wrong.
        message: String,
    },
    /// A cell's computation panicked (a bug in the target).
    #[error("target {target}, cell {cell} panicked: {message}")]
    CellPanicked {
        /// The target's id.
        target: String,
        /// The cell's id.
        cell: String,
        /// The panic payload, if it was a string.
        message: String,
    },
    /// Some cells failed; the others were computed and saved.
    #[error("{failed} of {total} cells failed; the first failure follows")]
    CellsFailed {
        /// Number of failed cells.
        failed: usize,
        /// Number of cells that were run.
        total: usize,
        /// The first failure, in registry order.
        #[source]
        first: Box<Error>,
    },
    /// A target could not build its report from its cells.
    #[error("target {target}: cannot build the report: {message}")]
    Report {
        /// The target's id.
        target: String,
        /// What went wrong.
        message: String,
    },
    /// A figure could not be drawn.
    #[error("cannot draw figure {name}: {message}")]
    Plot {
        /// The figure's file name.
        name: String,
        /// The plotting library's message.
        message: String,
    },
    /// A value could not be converted to or from JSON.
    #[error("JSON conversion failed for {what}")]
    Json {
        /// What was being converted.
        what: String,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// A file or directory could not be read or created.
    #[error("i/o error on {}", path.display())]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written atomically.
    #[error("cannot write {}", path.display())]
    Write {
        /// The file that was being written.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: rl_core::PersistError,
    },
    /// A shard directory cannot be merged.
    #[error("shard directory {}: {message}", dir.display())]
    Shard {
        /// The shard's output directory.
        dir: PathBuf,
        /// Why it was refused.
        message: String,
    },
    /// Two shards disagree on a cell, or a shard holds a cell of another
    /// matrix.
    #[error("cell {cell}: {message}")]
    MergeConflict {
        /// `target/cell`.
        cell: String,
        /// What was found.
        message: String,
    },
    /// Cells of the matrix are in none of the directories merged (or, with
    /// `cached_only`, not in the cache).
    #[error(
        "{missing} of {total} cells are missing (first: {first}); shards not found: {absent_shards}"
    )]
    MissingCells {
        /// Number of missing cells.
        missing: usize,
        /// Cells in the matrix.
        total: usize,
        /// Up to ten of them, `target/cell`.
        first: String,
        /// Shards `K/N` with no directory, or `none`.
        absent_shards: String,
    },
    /// A SLURM command failed.
    #[error("{command}: {message}")]
    Slurm {
        /// The command.
        command: String,
        /// Its output or status.
        message: String,
    },
    /// The worker thread pool could not be created.
    #[error("cannot start the worker threads")]
    ThreadPool(#[from] rayon::ThreadPoolBuildError),
    /// A child process (`cargo`) could not be started.
    #[error("cannot run {program}")]
    Spawn {
        /// The program that was started.
        program: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// The message followed by the messages of all its sources, separated
    /// by `": "`.
    pub fn chain(&self) -> String {
        let mut text = self.to_string();
        let mut source = std::error::Error::source(self);
        while let Some(cause) = source {
            text.push_str(": ");
            text.push_str(&cause.to_string());
            source = cause.source();
        }
        text
    }

    /// An [`Error::Json`] about `what`.
    pub fn json(what: impl Into<String>, source: serde_json::Error) -> Self {
        Error::Json {
            what: what.into(),
            source,
        }
    }
}
