//! The error type of the benchmark tools.

use std::fmt;

/// Why a corpus, a reference solve or a report could not be produced.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum BenchError {
    /// The MPC rejected its settings or inputs.
    Mpc(kestrel_mpc::MpcError),
    /// The MPC rejected its settings.
    MpcSettings(kestrel_mpc::MpcSettingsError),
    /// A Kestrel QP solver rejected its data.
    Qp(kestrel_qp::QpError),
    /// The flight controller, the plant or the scenario of the closed loop failed.
    ClosedLoop(String),
    /// clarabel rejected the problem or an update.
    Clarabel(String),
    /// A class could not be filled with instances meeting its definition.
    Underfilled {
        /// The class.
        class: &'static str,
        /// Instances found.
        found: usize,
        /// Instances wanted.
        wanted: usize,
    },
    /// Reading or writing a file failed.
    Io(String),
}

impl From<kestrel_oracle::OracleError> for BenchError {
    fn from(e: kestrel_oracle::OracleError) -> Self {
        Self::Clarabel(e.0)
    }
}

impl fmt::Display for BenchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Mpc(e) => write!(f, "MPC: {e}"),
            Self::MpcSettings(e) => write!(f, "MPC settings: {e}"),
            Self::Qp(e) => write!(f, "QP solver: {e}"),
            Self::ClosedLoop(e) => write!(f, "closed loop: {e}"),
            Self::Clarabel(e) => write!(f, "clarabel: {e}"),
            Self::Underfilled {
                class,
                found,
                wanted,
            } => write!(
                f,
                "class {class}: only {found} of {wanted} instances met the class definition"
            ),
            Self::Io(e) => write!(f, "I/O: {e}"),
        }
    }
}

impl std::error::Error for BenchError {}

impl From<kestrel_mpc::MpcSettingsError> for BenchError {
    fn from(e: kestrel_mpc::MpcSettingsError) -> Self {
        Self::MpcSettings(e)
    }
}

impl From<kestrel_mpc::MpcError> for BenchError {
    fn from(e: kestrel_mpc::MpcError) -> Self {
        Self::Mpc(e)
    }
}

impl From<kestrel_qp::QpError> for BenchError {
    fn from(e: kestrel_qp::QpError) -> Self {
        Self::Qp(e)
    }
}

impl From<std::io::Error> for BenchError {
    fn from(e: std::io::Error) -> Self {
        Self::Io(e.to_string())
    }
}
