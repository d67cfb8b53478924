//! Placeholder: the flight simulator (issue 4).
