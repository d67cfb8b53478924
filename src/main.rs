//! The `dovetail` binary: parse the command line, run one command, map the outcome to an exit
//! code once. No work happens here; see `dovetail::cli`.

use std::process::ExitCode;

fn main() -> ExitCode {
    let code = dovetail::cli::main();
    ExitCode::from(code as u8)
}
