//! Placeholder: tape post-processing (issue 8).
