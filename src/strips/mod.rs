//! Placeholder: strips, alignment and mosaic (issue 7).
