//! Why a message may not go further: the checks' (`validation`) and the adjustment
//! envelope's (`limits`) one error type.

/// A message that must not go further: what is wrong with it.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MessageError {
    #[error("{message}.{field} = {value} is not a finite number")]
    NotFinite {
        message: &'static str,
        field: &'static str,
        value: f32,
    },
    #[error("{message}.{field} = {value} is out of range ({range})")]
    OutOfRange {
        message: &'static str,
        field: &'static str,
        value: f64,
        range: &'static str,
    },
}
