use thiserror::Error;

/// Errors returned at sh-core's boundary.
#[derive(Debug, Error)]
pub enum ShError {
    /// An order outside `1..=max`.
    #[error("SH order {order} is not supported (1..={max})")]
    UnsupportedOrder {
        /// The order asked for.
        order: usize,
        /// The highest supported order.
        max: usize,
    },
    /// A coefficient slice of the wrong length for its order.
    #[error("{what} has {got} coefficients, order {order} needs {expected}")]
    WrongLength {
        /// Which argument.
        what: &'static str,
        /// Coefficients the order needs.
        expected: usize,
        /// Coefficients given.
        got: usize,
        /// The order.
        order: usize,
    },
    /// A length that is no order's coefficient count.
    #[error("{len} coefficients is not n*n for an order n in 1..=8")]
    NotASquare {
        /// The length given.
        len: usize,
    },
    /// A matrix that is not a rotation.
    #[error("not a rotation matrix: {reason}")]
    NotARotation {
        /// What is wrong with it.
        reason: String,
    },
    /// A zero, infinite or NaN direction.
    #[error("direction {dir:?} is not a finite non-zero vector")]
    BadDirection {
        /// The direction given.
        dir: [f64; 3],
    },
    /// An environment image that cannot be read or used.
    #[error("{path}: {reason}")]
    Image {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// Any other invalid argument.
    #[error("{0}")]
    Invalid(String),
}
