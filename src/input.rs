//! An input message of the node, and why one was rejected.

use crate::msgs::{AppliedForce, GripperState};

/// An input message.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    Force(AppliedForce),
    Gripper(GripperState),
}

/// Why an input was rejected: the offending field and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct InputError {
    pub field: String,
    pub reason: String,
}

pub(crate) fn reject<T>(field: impl Into<String>, reason: impl Into<String>) -> Result<T, InputError> {
    Err(InputError {
        field: field.into(),
        reason: reason.into(),
    })
}
