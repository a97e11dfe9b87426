//! Checks an opened service against the contract it was meant to have.
//!
//! iceoryx2 takes the settings given to `open_or_create` as *minimum requirements* when
//! the service already exists: a torque channel created by some other process with 4
//! publishers satisfies `max_publishers(1)`, and a second controller could then publish
//! beside the first. The one-publisher rule, the history and the overflow behaviour are
//! part of wbc's safety argument, so they must hold whoever created the service. After
//! opening, every wbc process therefore compares the service's static configuration (what
//! its creator chose) with the contract table and refuses any difference: a service built
//! with other settings was not built by wbc-ipc, and a difference that looks harmless
//! today (more subscribers, a deeper buffer) would still be a foreign process's choice.

use iceoryx2::service::static_config::event::StaticConfig as EventStatic;
use iceoryx2::service::static_config::publish_subscribe::StaticConfig as PubSubStatic;
use iceoryx2::service::static_config::request_response::StaticConfig as RpcStatic;

use crate::mode::RpcSettings;
use crate::service::{EventSettings, PubSubSettings};
use crate::IpcError;

/// One setting that differs: name, the contract's value, the service's value.
type Diff = (&'static str, String, String);

fn diff<T: PartialEq + core::fmt::Display>(name: &'static str, contract: T, found: T) -> Option<Diff> {
    (contract != found).then(|| (name, contract.to_string(), found.to_string()))
}

fn refuse(service: &str, d: Option<Diff>) -> Result<(), IpcError> {
    match d {
        None => Ok(()),
        Some((setting, contract, found)) => Err(IpcError::ContractViolated {
            service: service.to_owned(),
            setting,
            contract,
            found,
        }),
    }
}

/// The first setting of a publish–subscribe service that differs from `s`, publishers
/// first (the one that matters most: a second torque publisher drives the robot).
pub fn pubsub_difference(s: &PubSubSettings, c: &PubSubStatic) -> Option<Diff> {
    diff("max_publishers", s.max_publishers, c.max_publishers())
        .or_else(|| diff("history_size", s.history_size, c.history_size()))
        .or_else(|| diff("safe_overflow", s.safe_overflow, c.has_safe_overflow()))
        .or_else(|| diff("max_subscribers", s.max_subscribers, c.max_subscribers()))
        .or_else(|| diff("max_nodes", s.max_nodes, c.max_nodes()))
        .or_else(|| {
            diff(
                "subscriber_max_buffer_size",
                s.subscriber_buffer,
                c.subscriber_max_buffer_size(),
            )
        })
        .or_else(|| {
            diff(
                "subscriber_max_borrowed_samples",
                s.subscriber_max_borrowed,
                c.subscriber_max_borrowed_samples(),
            )
        })
}

/// The first setting of an event service that differs from `s` (wbc creates every event
/// service without a deadline and without the notifier life-cycle events).
pub fn event_difference(s: &EventSettings, c: &EventStatic) -> Option<Diff> {
    let none = |e: Option<iceoryx2::prelude::EventId>| e.map_or("none".to_owned(), |id| format!("{id:?}"));
    diff("max_notifiers", s.max_notifiers, c.max_notifiers())
        .or_else(|| diff("max_listeners", s.max_listeners, c.max_listeners()))
        .or_else(|| diff("max_nodes", s.max_nodes, c.max_nodes()))
        .or_else(|| diff("event_id_max_value", s.event_id_max_value, c.event_id_max_value()))
        .or_else(|| {
            let found = c.deadline().map_or("none".to_owned(), |d| format!("{d:?}"));
            diff("deadline", "none".to_owned(), found)
        })
        .or_else(|| {
            diff(
                "notifier_created_event",
                "none".to_owned(),
                none(c.notifier_created_event()),
            )
        })
        .or_else(|| {
            diff(
                "notifier_dropped_event",
                "none".to_owned(),
                none(c.notifier_dropped_event()),
            )
        })
        .or_else(|| {
            diff(
                "notifier_dead_event",
                "none".to_owned(),
                none(c.notifier_dead_event()),
            )
        })
}

/// The first setting of a request–response service that differs from `s` and the fixed
/// choices of [`crate::control_mode`] (safe overflow both ways, fire-and-forget allowed).
pub fn rpc_difference(s: &RpcSettings, c: &RpcStatic) -> Option<Diff> {
    diff("max_servers", s.max_servers, c.max_servers())
        .or_else(|| diff("max_clients", s.max_clients, c.max_clients()))
        .or_else(|| diff("max_nodes", s.max_nodes, c.max_nodes()))
        .or_else(|| {
            diff(
                "max_active_requests_per_client",
                s.max_active_requests_per_client,
                c.max_active_requests_per_client(),
            )
        })
        .or_else(|| {
            diff(
                "max_response_buffer_size",
                s.max_response_buffer_size,
                c.max_response_buffer_size(),
            )
        })
        .or_else(|| {
            diff(
                "safe_overflow_for_requests",
                true,
                c.has_safe_overflow_for_requests(),
            )
        })
        .or_else(|| {
            diff(
                "safe_overflow_for_responses",
                true,
                c.has_safe_overflow_for_responses(),
            )
        })
        .or_else(|| {
            diff(
                "fire_and_forget_requests",
                true,
                c.does_support_fire_and_forget_requests(),
            )
        })
}

/// Refuses a publish–subscribe service whose creator chose other settings than `s`.
pub fn check_pubsub(service: &str, s: &PubSubSettings, c: &PubSubStatic) -> Result<(), IpcError> {
    refuse(service, pubsub_difference(s, c))
}

/// Refuses an event service whose creator chose other settings than `s`.
pub fn check_event(service: &str, s: &EventSettings, c: &EventStatic) -> Result<(), IpcError> {
    refuse(service, event_difference(s, c))
}

/// Refuses a request–response service whose creator chose other settings than `s`.
pub fn check_rpc(service: &str, s: &RpcSettings, c: &RpcStatic) -> Result<(), IpcError> {
    refuse(service, rpc_difference(s, c))
}
