//! Placeholder: georeferencing (issue 7).
