"""The package opens every service with the settings wbc-ipc gives (from the Rust-generated
description), so either side may create a service first."""

import dataclasses

import wbc_channels as w


def test_every_pubsub_service_has_the_rust_settings(rust_layout):
    rust = rust_layout["settings"]["pubsub"]
    assert set(rust) == set(w.PUBSUB)
    for suffix, (_, settings) in w.PUBSUB.items():
        assert dataclasses.asdict(settings) == rust[suffix], suffix


def test_event_and_request_response_settings_match(rust_layout):
    assert dataclasses.asdict(w.EVENT) == rust_layout["settings"]["event"]
    rpc = dataclasses.asdict(w.MODE_RPC)
    assert {k: rpc[k] for k in rust_layout["settings"]["rpc"]} == rust_layout["settings"]["rpc"]

