//! A service created first by a process that is not wbc, with settings that satisfy
//! iceoryx2's "at least" check but not the contract, is refused by every wbc builder.

use iceoryx2::prelude::*;
use wbc_ipc::*;

fn service_name(names: &ChannelNames, channel: Channel) -> ServiceName {
    names.service_name(channel).as_str().try_into().unwrap()
}

/// The torque channel pre-created with 4 publishers, everything else as the contract:
/// before the check, a second controller could publish beside the first.
#[test]
fn a_torque_channel_created_with_four_publishers_is_refused() {
    let names = ChannelNames::unique_for_test("fourpub");
    let node = create_node("test-fourpub").unwrap();
    let s = PubSubSettings {
        max_publishers: 4,
        ..pubsub_settings(Channel::Torques)
    };
    let _foreign = s
        .configure(
            node.service_builder(&service_name(&names, Channel::Torques))
                .publish_subscribe::<TorqueCommand>(),
        )
        .create()
        .unwrap();
    let err = torque_command(&node, &names).unwrap_err();
    match &err {
        IpcError::ContractViolated {
            service,
            setting,
            contract,
            found,
        } => {
            assert_eq!(service, &names.service_name(Channel::Torques));
            assert_eq!(*setting, "max_publishers");
            assert_eq!(contract, "1");
            assert_eq!(found, "4");
        }
        e => panic!("unexpected {e:?}"),
    }
    let text = err.to_string();
    assert!(text.contains("max_publishers = 4"), "{text}");
    assert!(text.contains("some process other than wbc created it"), "{text}");
}

/// A history on the state channel (a late controller would get an old state), more
/// subscribers, a deeper buffer: each satisfies iceoryx2's "at least" check, and each is
/// refused, naming the setting.
#[test]
fn larger_limits_and_a_history_are_refused_on_every_pubsub_channel() {
    let node = create_node("test-larger").unwrap();
    let cases: [(Channel, &str); 3] = [
        (Channel::JointState, "history_size"),
        (Channel::GroundTruth, "max_subscribers"),
        (Channel::Telemetry, "subscriber_max_buffer_size"),
    ];
    for (k, (channel, setting)) in cases.into_iter().enumerate() {
        let names = ChannelNames::unique_for_test(&format!("larger{k}"));
        let c = pubsub_settings(channel);
        let b = node.service_builder(&service_name(&names, channel));
        let s = match setting {
            "history_size" => PubSubSettings {
                history_size: c.history_size + 1,
                ..c
            },
            "max_subscribers" => PubSubSettings {
                max_subscribers: c.max_subscribers + 8,
                ..c
            },
            _ => PubSubSettings {
                subscriber_buffer: c.subscriber_buffer * 2,
                ..c
            },
        };
        macro_rules! create {
            ($t:ty) => {
                s.configure(b.publish_subscribe::<$t>()).create().unwrap()
            };
        }
        let err = match channel {
            Channel::JointState => {
                let _f = create!(JointState);
                joint_state(&node, &names).unwrap_err()
            }
            Channel::GroundTruth => {
                let _f = create!(GroundTruth);
                ground_truth(&node, &names).unwrap_err()
            }
            _ => {
                let _f = create!(Telemetry);
                telemetry(&node, &names).unwrap_err()
            }
        };
        match err {
            IpcError::ContractViolated { setting: got, .. } => assert_eq!(got, setting, "{channel}"),
            e => panic!("{channel}: unexpected {e:?}"),
        }
    }
}

/// The torque event with 4 notifiers and the mode service with 2 servers (a second plant
/// could answer mode requests) are refused the same way.
#[test]
fn an_event_with_more_notifiers_and_an_rpc_with_more_servers_are_refused() {
    let names = ChannelNames::unique_for_test("evrpc");
    let node = create_node("test-evrpc").unwrap();
    let e = event_settings(Channel::Torques);
    let _ev = node
        .service_builder(&service_name(&names, Channel::Torques))
        .event()
        .max_notifiers(4)
        .max_listeners(e.max_listeners)
        .max_nodes(e.max_nodes)
        .event_id_max_value(e.event_id_max_value)
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .disable_notifier_dead_event()
        .create()
        .unwrap();
    match torque_event(&node, &names).unwrap_err() {
        IpcError::ContractViolated { setting, found, .. } => {
            assert_eq!((setting, found.as_str()), ("max_notifiers", "4"))
        }
        e => panic!("unexpected {e:?}"),
    }

    let r = MODE_RPC_SETTINGS;
    let _rpc = node
        .service_builder(&service_name(&names, Channel::ControlMode))
        .request_response::<ModeRequest, ModeResponse>()
        .max_servers(2)
        .max_clients(r.max_clients)
        .max_nodes(r.max_nodes)
        .max_active_requests_per_client(r.max_active_requests_per_client)
        .max_response_buffer_size(r.max_response_buffer_size)
        .enable_safe_overflow_for_requests(true)
        .enable_safe_overflow_for_responses(true)
        .enable_fire_and_forget_requests(true)
        .create()
        .unwrap();
    match control_mode(&node, &names).unwrap_err() {
        IpcError::ContractViolated { setting, found, .. } => {
            assert_eq!((setting, found.as_str()), ("max_servers", "2"))
        }
        e => panic!("unexpected {e:?}"),
    }
}

/// The contract's own services pass the check (every channel, both ends).
#[test]
fn services_created_by_wbc_pass_the_check() {
    let names = ChannelNames::unique_for_test("ownpass");
    let node = create_node("test-ownpass").unwrap();
    joint_state(&node, &names).unwrap();
    joint_info(&node, &names).unwrap();
    for s in FtSensor::ALL {
        ft_measure(&node, &names, s).unwrap();
    }
    torque_command(&node, &names).unwrap();
    telemetry(&node, &names).unwrap();
    ground_truth(&node, &names).unwrap();
    bridge_timing(&node, &names).unwrap();
    push_request(&node, &names).unwrap();
    state_event(&node, &names).unwrap();
    torque_event(&node, &names).unwrap();
    control_mode(&node, &names).unwrap();
    // Opened a second time (now they exist): still accepted.
    torque_command(&node, &names).unwrap();
    torque_event(&node, &names).unwrap();
    control_mode(&node, &names).unwrap();
}

/// A node that cannot be created says what to check, not only iceoryx2's reason.
#[test]
fn a_node_creation_failure_says_what_to_check() {
    use iceoryx2::prelude::Path as IoxPath;
    let mut config = iceoryx2::config::Config::default();
    // A root path no process can create files under.
    config
        .global
        .set_root_path(&IoxPath::new(b"/proc/wbc-no-such-dir/").unwrap());
    let err = create_node_with_config("test-nodefail", &config).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, IpcError::Node { .. }), "{err:?}");
    assert!(text.contains("belong to this user"), "{text}");
    assert!(text.contains("docs/security.md"), "{text}");
}
