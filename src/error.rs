//! The crate's error type: every rejected input and every failed device call says what and why.

/// Errors of the `asg` library.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An input value is out of its domain (NaN, negative bandwidth, non-unit vector, ...).
    #[error("invalid {what}: {why}")]
    InvalidInput {
        /// Which input (e.g. "frame", "lambda").
        what: &'static str,
        /// Why it was rejected, with the offending value.
        why: String,
    },
    /// A method was asked for a result outside the range where its formula is finite.
    #[error("{method}: {why}")]
    OutOfDomain {
        /// The operator and method (e.g. "integral/simple").
        method: &'static str,
        /// Why no finite answer exists.
        why: String,
    },
    /// No Vulkan loader or no usable device.
    #[error("no Vulkan device: {0}")]
    NoDevice(String),
    /// A Vulkan call failed.
    #[error("Vulkan call {call} failed: {result}")]
    Vulkan {
        /// The failing entry point.
        call: &'static str,
        /// The `VkResult`, as text.
        result: String,
    },
    /// Device memory could not be allocated or mapped.
    #[error("device memory: {0}")]
    Memory(String),
    /// A batch was malformed (empty, mismatched lengths, too large).
    #[error("bad batch: {0}")]
    Batch(String),
}

/// `Result` with the crate's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;

impl Error {
    /// Shorthand for [`Error::InvalidInput`].
    pub fn invalid(what: &'static str, why: impl Into<String>) -> Self {
        Error::InvalidInput {
            what,
            why: why.into(),
        }
    }
}
