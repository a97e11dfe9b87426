#![allow(dead_code)]
//! The `wbc-ipc-echo` peer of the multi-process tests: starting it, reading its stdout
//! and waiting for its `ready` line. Each test binary uses only part of it.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use wbc_ipc::{ChannelNames, JointInfo, Tx};

/// Kills the peer if the test fails before it exits by itself.
pub struct Peer(pub Child);

impl Drop for Peer {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// Starts `wbc-ipc-echo` on the prefixes of `names` with the further `args`.
pub fn spawn_echo(names: &ChannelNames, args: &[&str], stdout: Stdio) -> Peer {
    Peer(
        Command::new(env!("CARGO_BIN_EXE_wbc-ipc-echo"))
            .args(["--robot", names.robot(), "--controller", names.controller()])
            .args(args)
            .stdout(stdout)
            .spawn()
            .expect("spawn wbc-ipc-echo"),
    )
}

/// The peer's stdout lines, read on a thread so that a silent peer cannot hang the test
/// (the peer must have been spawned with `Stdio::piped()`).
pub fn stdout_lines(peer: &mut Peer) -> mpsc::Receiver<String> {
    let (line_tx, line_rx) = mpsc::channel();
    let stdout = peer.0.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if line_tx.send(line).is_err() {
                break;
            }
        }
    });
    line_rx
}

/// The peer's first line, within 20 s. Like the plant's tick, it keeps updating the info
/// publisher's connections meanwhile, which is what hands the history (the joint info) to
/// the peer once it subscribed.
pub fn ready_line(info_tx: &Tx<JointInfo>, lines: &mpsc::Receiver<String>) -> String {
    let t0 = Instant::now();
    loop {
        info_tx.update_connections().unwrap();
        match lines.recv_timeout(Duration::from_millis(1)) {
            Ok(line) => break line,
            Err(mpsc::RecvTimeoutError::Timeout) if t0.elapsed() < Duration::from_secs(20) => {}
            Err(e) => panic!("no ready line from wbc-ipc-echo: {e}"),
        }
    }
}
