use thiserror::Error;

/// Errors returned at sh-core's boundary.
#[derive(Debug, Error)]
pub enum ShError {
    #[error("SH order {order} is not supported (1..={max})")]
    UnsupportedOrder { order: usize, max: usize },
    #[error("{what} has {got} coefficients, order {order} needs {expected}")]
    WrongLength {
        what: &'static str,
        expected: usize,
        got: usize,
        order: usize,
    },
    #[error("{len} coefficients is not n*n for an order n in 1..=8")]
    NotASquare { len: usize },
    #[error("not a rotation matrix: {reason}")]
    NotARotation { reason: String },
    #[error("direction {dir:?} is not a finite non-zero vector")]
    BadDirection { dir: [f64; 3] },
    #[error("{path}: {reason}")]
    Image { path: String, reason: String },
    #[error("{0}")]
    Invalid(String),
}
