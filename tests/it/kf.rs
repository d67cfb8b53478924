//! kf integration tests (filled in below).
