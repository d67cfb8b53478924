//! Flight tapes (issue 4): round trips through dovetail's writer and reader, interoperability
//! with the Python `mcap` + `mcap-ros2-support` packages both ways, a corpus of malformed
//! tapes, random byte flips, tapes cut short, and `dovetail inspect`.

pub mod fixtures;

mod corpus;
mod cut;
mod flips;
mod inspect;
mod interop;
mod roundtrip;

use std::path::Path;

use dovetail::tape::{ReadOptions, Tape, TapeMessage, TapeProblem};

/// Opens `path` and reads every message; returns the tape, the messages and the problems.
pub fn read_all(path: &Path, options: &ReadOptions) -> (Tape, Vec<TapeMessage>, Vec<TapeProblem>) {
    let tape = Tape::open(path, options).unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    let mut stream = tape.messages().expect("stream");
    let messages: Vec<TapeMessage> = stream.by_ref().collect();
    let problems = stream.problems().to_vec();
    (tape, messages, problems)
}

/// Read options that require nothing and do not log.
pub fn quiet() -> ReadOptions {
    ReadOptions { log_problems: false, required: vec![], ..ReadOptions::default() }
}
