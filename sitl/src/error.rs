//! Errors of the simulator library.

#[derive(Debug, thiserror::Error)]
pub enum SitlError {
    #[error("invalid simulator configuration: {0}")]
    Config(String),
    #[error("I/O error: {0}")]
    Io(#[from] std::io::Error),
    #[error("cannot encode MAVLink frame: {0}")]
    Encode(String),
}
