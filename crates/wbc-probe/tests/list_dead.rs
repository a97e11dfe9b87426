//! `list` marks the node of a killed process as dead, and `--cleanup` removes it. In a
//! test binary of its own: any node creation elsewhere in the process would clean the
//! dead node up before `list` sees it.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use wbc_ipc::ChannelNames;

#[test]
fn a_killed_recorder_leaves_a_dead_node_that_cleanup_removes() {
    let names = ChannelNames::unique_for_test("dead");
    let csv = std::env::temp_dir().join(format!("wbc-probe-dead-{}.csv", std::process::id()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_wbc-probe"))
        .args(["record", "--out"])
        .arg(&csv)
        .args([
            "--prefix",
            names.robot(),
            "--controller-prefix",
            names.controller(),
        ])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id() as i32;
    // Wait until its node exists, then kill it without giving it a chance to clean up.
    let start = Instant::now();
    loop {
        let r = wbc_probe::list::run(false, false).unwrap();
        if r.nodes.iter().any(|n| n.pid == Some(pid)) {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the recorder's node never appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();

    let r = wbc_probe::list::run(false, false).unwrap();
    let node = r
        .nodes
        .iter()
        .find(|n| n.pid == Some(pid))
        .expect("the killed node is still listed");
    assert_eq!(node.state, "dead");
    assert_eq!(node.name, "wbc-probe-record");
    assert!(wbc_probe::list::table(&r).contains("DEAD"));

    let r = wbc_probe::list::run(false, true).unwrap();
    assert!(
        r.cleaned.iter().any(|c| c.contains("wbc-probe-record")),
        "{:?}",
        r.cleaned
    );
    assert!(r.nodes.iter().all(|n| n.pid != Some(pid)));
    let _ = std::fs::remove_file(&csv);
}
