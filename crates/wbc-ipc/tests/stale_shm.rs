//! A process killed while iceoryx2 was creating one of its shared-memory objects leaves a
//! zero-sized, write-only file behind; iceoryx2 0.10 then hangs forever in every later
//! node creation (see `remove_unfinished_shared_memory`). This test builds exactly that
//! leftover, in an iceoryx2 instance of its own (own root path and file prefix, so that it
//! neither sees nor disturbs anything else on the machine), and checks that creating a
//! node returns.
//!
//! One test in this binary on purpose: it forks, which is only sound while no other test
//! thread can hold a lock (the allocator's, say) at the moment of the fork.

use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, SystemTime};

use wbc_ipc::iceoryx2::config::Config;
use wbc_ipc::iceoryx2::prelude::{FileName, Path, SemanticString};
use wbc_ipc::{create_node_with_config, joint_state, ChannelNames};

fn private_config(tag: &str) -> (Config, String, PathBuf) {
    let prefix = format!("wbct{}{tag}_", std::process::id());
    let root = PathBuf::from(format!("/tmp/wbc-test-iox2-{}-{tag}/", std::process::id()));
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).unwrap();
    config
        .global
        .set_root_path(&Path::new(root.to_str().unwrap().as_bytes()).unwrap());
    (config, prefix, root)
}

fn shm_files(prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect()
}

#[test]
fn node_creation_survives_a_process_killed_while_creating_a_service() {
    let (config, prefix, root) = private_config("st");
    let names = ChannelNames::unique_for_test("stale");

    // A child creates a node and a service, then dies without any cleanup, as under
    // SIGKILL (`_exit` runs no destructors; the kernel releases its node's lock).
    // SAFETY: this binary runs one test, so no other thread exists that could hold a lock
    // across the fork; the child only uses iceoryx2 and then `_exit`s.
    let pid = unsafe { libc::fork() };
    assert!(pid >= 0, "fork failed");
    if pid == 0 {
        let code = match create_node_with_config("doomed", &config)
            .ok()
            .and_then(|node| joint_state(&node, &names).ok().map(|s| (node, s)))
        {
            Some(kept) => {
                std::mem::forget(kept);
                0
            }
            None => 1,
        };
        unsafe { libc::_exit(code) };
    }
    let mut status = 0;
    assert_eq!(unsafe { libc::waitpid(pid, &mut status, 0) }, pid);
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "child failed"
    );

    // Turn its service's dynamic storage into what an interrupted creation leaves: size 0,
    // write-only, and not fresh.
    let dynamic: Vec<PathBuf> = shm_files(&prefix)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "dynamic"))
        .collect();
    assert!(!dynamic.is_empty(), "the child's service left no dynamic storage");
    let old = SystemTime::now() - Duration::from_secs(60);
    for path in &dynamic {
        let file = std::fs::OpenOptions::new().write(true).open(path).unwrap();
        file.set_len(0).unwrap();
        file.set_modified(old).unwrap();
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o200)).unwrap();
    }

    // Creating a node cleans up after the dead child; without the sweep this never returns.
    let (tx, rx) = mpsc::channel();
    let cfg = config.clone();
    std::thread::spawn(move || {
        let result = create_node_with_config("survivor", &cfg).map(|_| ());
        let _ = tx.send(result.map_err(|e| e.to_string()));
    });
    let outcome = rx.recv_timeout(Duration::from_secs(30));

    for path in shm_files(&prefix) {
        let _ = std::fs::remove_file(path);
    }
    let _ = std::fs::remove_dir_all(&root);

    match outcome {
        Ok(Ok(())) => {}
        Ok(Err(e)) => panic!("node creation failed: {e}"),
        Err(_) => panic!("node creation hung on the unfinished shared-memory object"),
    }
    for path in &dynamic {
        assert!(!path.exists(), "{} was not removed", path.display());
    }
}
