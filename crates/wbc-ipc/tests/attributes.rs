//! Service attributes: a service created by another wbc process carries them, and a
//! service created without them (a tool using plain iceoryx2 calls) still opens.

mod common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use wbc_ipc::iceoryx2::prelude::*;
use wbc_ipc::{create_node, joint_state, pubsub_settings, Channel, ChannelNames, JointState, TorqueCommand};

fn attribute(set: &AttributeSet, key: &str) -> Option<String> {
    set.iter().find(|a| a.key() == key).map(|a| a.value().to_string())
}

#[test]
fn a_service_created_by_another_wbc_process_shows_its_attributes() {
    let names = ChannelNames::unique_for_test("attrs");
    // The echo creates the torque publisher and the joint-info subscriber at start, then
    // waits (here up to 20 s) for a joint description that never comes.
    let _peer = common::spawn_echo(&names, &["--count", "1", "--idle-ms", "20000"], Stdio::null());
    let node = create_node("test-attributes").unwrap();
    let torques = ServiceName::new(&names.service_name(Channel::Torques)).unwrap();
    let info = ServiceName::new(&names.service_name(Channel::JointInfo)).unwrap();
    let t0 = Instant::now();
    // Plain `open` (never creates), so the service seen is the echo's.
    let factory = loop {
        match node
            .service_builder(&torques)
            .publish_subscribe::<TorqueCommand>()
            .open()
        {
            Ok(f) => break f,
            Err(e) if t0.elapsed() > Duration::from_secs(20) => panic!("echo never created {torques}: {e:?}"),
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    };
    let set = factory.attributes();
    assert_eq!(attribute(set, "wbc.contract").as_deref(), Some("1"));
    assert_eq!(
        attribute(set, "wbc.doc").as_deref(),
        Some("docs/channels.md#torquecommand")
    );
    assert!(attribute(set, "wbc.units").is_some_and(|u| u.contains("tau Nm")));
    assert_eq!(set.number_of_attributes(), wbc_ipc::attributes::KEYS.len());

    let info_factory = loop {
        match node
            .service_builder(&info)
            .publish_subscribe::<wbc_ipc::JointInfo>()
            .open()
        {
            Ok(f) => break f,
            Err(e) if t0.elapsed() > Duration::from_secs(20) => panic!("echo never created {info}: {e:?}"),
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    };
    assert_eq!(
        attribute(info_factory.attributes(), "wbc.doc").as_deref(),
        Some("docs/channels.md#jointinfo")
    );
}

#[test]
fn a_service_created_without_attributes_still_opens() {
    let names = ChannelNames::unique_for_test("noattrs");
    let node = create_node("test-no-attributes").unwrap();
    let s = pubsub_settings(Channel::JointState);
    let name = ServiceName::new(&names.service_name(Channel::JointState)).unwrap();
    // What a tool written from the documentation does: the contract's settings, no attributes.
    let foreign = s
        .configure(node.service_builder(&name).publish_subscribe::<JointState>())
        .create()
        .unwrap();
    let topic = joint_state(&node, &names).expect("wbc opens a service without attributes");
    assert_eq!(topic.port_factory().attributes().number_of_attributes(), 0);
    let tx = topic.publisher().unwrap();
    let rx = foreign.subscriber_builder().create().unwrap();
    tx.publish(&JointState {
        n: 7,
        ..JointState::zeroed()
    })
    .unwrap();
    assert_eq!(rx.receive().unwrap().map(|s| s.payload().n), Some(7));
}
