//! One invalid field of a request, named by where it is.

/// One invalid field, named by an RFC 6901 pointer into the request.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldIssue {
    pub pointer: String,
    pub message: String,
}

impl FieldIssue {
    pub fn new(pointer: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            pointer: pointer.into(),
            message: message.into(),
        }
    }
}
