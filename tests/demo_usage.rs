//! `scripts/demo` refuses bad usage before it builds or starts anything (exit status 2,
//! with the reason): a push on a link the model does not have, an `--out` that is a file.

use std::path::PathBuf;
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs the demo with `--no-build` (the checks come before the binaries are looked for).
fn demo(args: &[&str]) -> Output {
    Command::new("bash")
        .arg(root().join("scripts/demo"))
        .arg("--no-build")
        .args(args)
        .output()
        .expect("bash runs")
}

#[test]
fn a_push_on_an_unknown_link_is_a_usage_error() {
    let out = demo(&["--push", "nolink,1,0,0,1,1", "--duration", "0.1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("has no link 'nolink'"), "{err}");
    // A link of the model passes the check: the demo goes on to look for its binaries,
    // which are not in an empty target folder (exit 1, not a usage error).
    let empty = std::env::temp_dir().join(format!("wbc-demo-no-target-{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let out = Command::new("bash")
        .arg(root().join("scripts/demo"))
        .args(["--no-build", "--push", "chest,1,0,0,1,1", "--duration", "0.1"])
        .env("CARGO_TARGET_DIR", &empty)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&empty);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("wbc-plant is missing"), "{err}");
}

#[test]
fn an_out_that_is_a_file_is_a_usage_error() {
    let file = std::env::temp_dir().join(format!("wbc-demo-out-file-{}", std::process::id()));
    std::fs::write(&file, "").unwrap();
    let out = demo(&["--out", file.to_str().unwrap()]);
    let _ = std::fs::remove_file(&file);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("exists and is not a directory"), "{err}");
}
