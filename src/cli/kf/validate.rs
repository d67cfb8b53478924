//! `kf validate`: prints the briefing's testability coverage matrix, each cell pass or FAIL,
//! then the numbers behind every cell; exits 1 when any cell fails.
//! Must not: hide a failed cell in the summary.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use super::emit_json;
use crate::exit;
use crate::kf::validate::{validate, Row};

#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// Print the whole validation as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the JSON to this file instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

fn mark(row: &Row, case: usize) -> &'static str {
    match row.cells.iter().find(|c| c.case == case) {
        Some(c) if c.pass => "pass",
        Some(_) => "FAIL",
        None => "",
    }
}

fn print_rows(title: &str, rows: &[Row], cases: bool) {
    println!("{title}");
    if cases {
        println!("{:<100} {:>6} {:>6} {:>6} {:>6}", "FUNCTION", "CASE 1", "CASE 2", "CASE 3", "CASE 4");
    }
    for r in rows {
        let name: String = if r.function.chars().count() > 99 {
            r.function.chars().take(96).collect::<String>() + "..."
        } else {
            r.function.to_string()
        };
        if cases {
            println!("{name:<100} {:>6} {:>6} {:>6} {:>6}", mark(r, 1), mark(r, 2), mark(r, 3), mark(r, 4));
        } else {
            let all = r.cells.iter().all(|c| c.pass);
            println!("{name:<100} {:>6}", if all { "pass" } else { "FAIL" });
        }
    }
    println!();
}

pub fn run(a: &ValidateArgs) -> Result<i32> {
    let v = validate();
    let code = if v.all_pass() { exit::SUCCESS } else { exit::ERROR };
    if emit_json(a.json, a.out.as_deref(), &serde_json::to_value(&v)?)? {
        return Ok(code);
    }
    print_rows("TESTABILITY COVERAGE MATRIX (seed briefing, 1991), every cell checked by dovetail", &v.matrix, true);
    print_rows("DOVETAIL EXTENSIONS", &v.extensions, false);
    println!("NUMBERS BEHIND EACH CELL");
    for r in v.matrix.iter().chain(&v.extensions) {
        println!("{}", r.function);
        for c in &r.cells {
            let case = if c.case == 0 { "      ".to_string() } else { format!("case {}", c.case) };
            println!("  {case} {:<4}  {}", if c.pass { "pass" } else { "FAIL" }, c.detail);
        }
    }
    println!();
    println!("{} cells passed, {} failed", v.passed, v.failed);
    Ok(code)
}
