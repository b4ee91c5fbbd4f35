//! Why a plot could not be drawn, and the result type of the drawing code.

/// Why a plot could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// The plot does not exist for this result (e.g. `tracking` without simulation): a 404/409.
    #[error("plot `{kind}` is not available: {reason}")]
    NotAvailable { kind: &'static str, reason: String },
    /// The name is not a plot (from `FromStr`).
    #[error("unknown plot `{name}`; expected one of: {expected}")]
    UnknownKind { name: String, expected: String },
    /// plotters failed while drawing (a bug, not the caller's fault).
    #[error("drawing the plot failed: {0}")]
    Render(String),
}

pub(crate) type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

/// A plotters failure as a [`PlotError::Render`].
pub(crate) fn render_error(e: Box<dyn std::error::Error>) -> PlotError {
    PlotError::Render(e.to_string())
}
