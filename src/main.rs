//! The `dovetail` binary: parse the command line, run one command, map the outcome to an exit
//! code once. No work happens here; see `dovetail::cli`.

use std::process::ExitCode;

fn main() -> ExitCode {
    // A closed pipe (`dovetail … | head`) ends the process quietly, as it does any Unix tool,
    // instead of failing the next print: Rust starts with SIGPIPE ignored.
    #[cfg(unix)]
    // SAFETY: called first, before any thread exists; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let code = dovetail::cli::main();
    ExitCode::from(code as u8)
}
