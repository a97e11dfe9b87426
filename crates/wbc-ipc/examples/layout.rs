//! Prints the byte layout of every wbc message, computed from the Rust types
//! (`wbc_ipc::layout`), or brings the layout tables of `docs/channels.md` up to date.
//!
//!     cargo run -p wbc-ipc --example layout -- --json              # for tools (the Python tests)
//!     cargo run -p wbc-ipc --example layout -- --markdown          # fresh tables
//!     cargo run -p wbc-ipc --example layout -- --update docs/channels.md
//!     cargo run -p wbc-ipc --example layout -- --check docs/channels.md

use std::process::ExitCode;

use wbc_ipc::layout::{messages, sync_doc, to_json, to_markdown};

const USAGE: &str = "usage: layout --json | --markdown | --update FILE | --check FILE";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let all = messages();
    for m in &all {
        if let Err(e) = m.check_tiling() {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    }
    match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["--json"] => print!("{}", to_json(&all)),
        ["--markdown"] => print!("{}", to_markdown(&all)),
        [flag @ ("--update" | "--check"), path] => {
            let doc = match std::fs::read_to_string(path) {
                Ok(d) => d,
                Err(e) => {
                    eprintln!("error: cannot read {path}: {e}");
                    return ExitCode::FAILURE;
                }
            };
            let synced = match sync_doc(&doc, &all) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {path}:{e}");
                    return ExitCode::FAILURE;
                }
            };
            if *flag == "--update" && synced.text != doc {
                if let Err(e) = std::fs::write(path, &synced.text) {
                    eprintln!("error: cannot write {path}: {e}");
                    return ExitCode::FAILURE;
                }
                eprintln!("{path}: layout tables updated");
            }
            if *flag == "--check" && synced.text != doc {
                eprintln!("{path}: layout tables are out of date; run with --update {path}");
                return ExitCode::FAILURE;
            }
            if !synced.undocumented.is_empty() {
                eprintln!(
                    "{path}: fields without unit/frame/meaning: {}",
                    synced.undocumented.join(", ")
                );
                return ExitCode::FAILURE;
            }
        }
        _ => {
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    }
    ExitCode::SUCCESS
}
