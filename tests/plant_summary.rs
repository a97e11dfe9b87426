//! `wbc-probe summarize` reads a summary that `wbc-plant` really wrote (not a hand-built
//! struct): the file parses as the contract's `PlantRunSummary`, the plant writes
//! `max_foot_slip_m` as `{left, right}`, and the probe must use it.

use std::time::Duration;

use wbc_e2e::{repo, Proc};

#[test]
fn the_probe_reads_the_slip_of_a_real_plant_summary() {
    let dir = std::env::temp_dir().join(format!("wbc-e2e-plant-summary-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let summary = dir.join("plant-summary.json");
    let prefix = format!("/e2e-slip-{}", std::process::id());
    let controller = format!("{prefix}-wbc");
    let config = repo().join("config/plant.toml");
    let mut plant = Proc::spawn(
        "wbc-plant",
        &[
            "--config",
            config.to_str().unwrap(),
            "--mode",
            "fast",
            "--duration",
            "0.2",
            "--prefix",
            &prefix,
            "--controller-prefix",
            &controller,
            "--summary",
            summary.to_str().unwrap(),
        ],
        &dir.join("plant.log"),
    );
    let status = plant.wait(Duration::from_secs(120)).expect("the plant ends");
    let log = std::fs::read_to_string(dir.join("plant.log")).unwrap_or_default();
    assert!(status.success(), "{log}");
    let text = std::fs::read_to_string(&summary).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    // Read independently of the typed struct, by the names docs/plant.md gives.
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let slip = &v["max_foot_slip_m"];
    let (left, right) = (slip["left"].as_f64().unwrap(), slip["right"].as_f64().unwrap());
    let typed: wbc_ipc::plant_summary::PlantRunSummary =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("not a PlantRunSummary: {e}\n{text}"));
    // Written back, the typed summary is the file: no field the plant writes is unknown to it.
    assert_eq!(serde_json::to_value(&typed).unwrap(), v);
    let facts = wbc_probe::summarize::plant_facts(&typed);
    assert_eq!(facts.max_foot_slip_m, Some(left.max(right)), "{v}");
    assert!(!facts.fell);
    assert_eq!(v["final"]["fell"].as_bool(), Some(false));
}
