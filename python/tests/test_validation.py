"""The package checks what it is given and raises its own documented exceptions
(``wbc_channels.WbcChannelsError`` and its kinds), as wbc's Rust side does: before these
checks a prefix without ``/`` opened a channel no wbc process uses, ``receive`` copied a
2280-byte ``JointInfo`` out of a 72-byte F/T sample, ``mode = 2**40`` was sent as idle, a
request without an answer raised ``ValueError`` and ``timeout = nan`` waited for ever."""

import math
import os
import time

import pytest

import wbc_channels as w


def _names(tag):
    base = f"/pyval{os.getpid()}-{tag}"
    return w.ChannelNames(robot=base + "/icub", controller=base + "/wbc")


@pytest.mark.parametrize(
    "prefix, reason",
    [
        ("icub", "must start with '/'"),
        ("", "must start with '/'"),
        ("/", "must name something after '/'"),
        ("/icub/", "must not end with '/'"),
        ("/a//b", "must not contain '//'"),
        ("/my robot", "may contain only"),
        ("/robot\u00e9", "may contain only"),
        ("/" + "a" * 128, "longer than 128 bytes"),
    ],
)
def test_prefixes_follow_the_rust_rule(prefix, reason):
    with pytest.raises(w.InvalidPrefix, match=reason):
        w.ChannelNames(robot=prefix)
    with pytest.raises(w.InvalidPrefix, match=reason):
        w.ChannelNames(controller=prefix)
    # One base class for every refusal of the package, and the standard kind beside it.
    with pytest.raises(w.WbcChannelsError):
        w.ChannelNames(robot=prefix)
    with pytest.raises(ValueError):
        w.ChannelNames(robot=prefix)


def test_good_prefixes_are_taken():
    for p in ["/icub", "/icubSim", "/lab-2/robot_1.a"]:
        assert w.ChannelNames(robot=p).robot == p


def test_receive_refuses_a_class_that_is_not_the_channels_payload():
    node = w.create_node("pyval-payload")
    names = _names("payload")
    ft = w.subscriber(w.ft_measure(node, "l_foot_ft", names), "/l_foot_ft/measures:o")
    with pytest.raises(w.WrongPayload, match="JointInfo") as e:
        w.receive(ft, w.JointInfo)
    assert isinstance(e.value, TypeError)
    with pytest.raises(w.WrongPayload):
        w.latest(ft, w.JointState)
    # Its own payload is fine (nothing published: None).
    assert w.receive(ft, w.FtMeasure) is None
    assert w.latest(ft, w.FtMeasure) is None
    # A raw iceoryx2 subscriber cannot be checked: refused, with what to use instead.
    raw = w.joint_state(node, names).subscriber_builder().create()
    with pytest.raises(w.WrongPayload, match="wbc_channels.subscriber"):
        w.receive(raw, w.JointState)
    with pytest.raises(w.InvalidArgument, match="not a wbc publish-subscribe channel"):
        w.subscriber(w.joint_state(node, names), "/joints/nothing:o")


def test_mode_requests_check_the_mode_and_the_timeout():
    node = w.create_node("pyval-mode")
    names = _names("mode")
    client = w.ModeClient(node, names)
    for mode in [2**40, 3, -1]:
        with pytest.raises(w.InvalidArgument, match="not a control mode"):
            client.request(mode, timeout=0.1)
    for timeout in [math.nan, math.inf, 0.0, -1.0, "soon"]:
        with pytest.raises(w.InvalidArgument, match="timeout"):
            client.request(w.ControlMode.POSITION, timeout=timeout)
    # No plant: NoServer, at once.
    with pytest.raises(w.NoServer):
        client.request(w.ControlMode.POSITION, timeout=0.1)


def test_an_unanswered_request_is_a_timeout_error():
    node = w.create_node("pyval-silent")
    names = _names("silent")
    # A server that never answers.
    server = w.control_mode(node, names).server_builder().create()
    client = w.ModeClient(node, names)
    start = time.monotonic()
    with pytest.raises(TimeoutError, match="POSITION"):
        client.request(w.ControlMode.POSITION, timeout=0.2)
    assert 0.15 < time.monotonic() - start < 5.0
    del server
