"""Python talks to a running plant and controller through the package alone.

Phase 1 (lock step, prefixes private to this test): the package *creates* every service
first, with the contract's settings, then ``wbc-plant --mode lockstep`` and
``wbc-controller --mode lockstep`` start and must accept them (a weaker setting would
make them refuse the channel); Python receives the controller's telemetry until the
controller balances, and the robot's joint state.

Phase 2: a second plant, which creates its own services; Python opens them (its
requirements must not exceed what the plant created), reads their iceoryx2 attributes and
requests control modes over the request-response service.
"""

import os
import signal
import subprocess
import time

import pytest

import wbc_channels as w

WALL_TIMEOUT = 120.0


def _names(tag):
    base = f"/pytest{os.getpid()}-{tag}"
    return w.ChannelNames(robot=base + "/icub", controller=base + "/wbc")


class _Procs:
    def __init__(self):
        self.procs = []

    def start(self, *args):
        p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.procs.append(p)
        return p

    def alive_or_fail(self):
        for p in self.procs:
            if p.poll() is not None:
                pytest.fail(f"{p.args[0]} exited with {p.returncode}: {p.stderr.read()[-2000:]}")

    def stop(self):
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def procs():
    p = _Procs()
    yield p
    p.stop()


def test_python_follows_a_lockstep_run(wbc_bin, controller_config, procs):
    names = _names("lockstep")
    node = w.create_node("pytest-live")
    # Created by Python before any wbc process exists.
    factories = {suffix: w.open_pubsub(node, names, suffix) for suffix in w.PUBSUB}
    events = [w.state_event(node, names), w.torque_event(node, names)]
    mode_service = w.control_mode(node, names)
    assert w.attributes(factories["/telemetry:o"]) == {}
    telemetry_rx = w.subscriber(factories["/telemetry:o"], "/telemetry:o")
    state_rx = w.subscriber(factories["/joints/state:o"], "/joints/state:o")
    info_rx = w.subscriber(factories["/joints/info:o"], "/joints/info:o")

    prefixes = ["--prefix", names.robot, "--controller-prefix", names.controller]
    procs.start(str(wbc_bin / "wbc-plant"), "--mode", "lockstep", "--duration", "60", *prefixes)
    procs.start(
        str(wbc_bin / "wbc-controller"), "--config", str(controller_config), "--mode", "lockstep",
        "--duration", "59", *prefixes,
    )

    states, info, seen_states, last = [], None, set(), None
    balancing_ticks, last_seq = 0, 0
    t0 = time.monotonic()
    while balancing_ticks < 200:
        if time.monotonic() - t0 > WALL_TIMEOUT:
            pytest.fail(f"controller states seen: {sorted(seen_states)}, {len(states)} joint states")
        procs.alive_or_fail()
        info = w.latest(info_rx, w.JointInfo) or info
        s = w.latest(state_rx, w.JointState)
        if s is not None:
            states.append(s)
        while (t := w.receive(telemetry_rx, w.Telemetry)) is not None:
            assert t.header.seq > last_seq
            last_seq, last = t.header.seq, t
            seen_states.add(w.ControllerState(t.controller_state))
            if t.controller_state == w.ControllerState.BALANCING:
                balancing_ticks += 1
                com = list(t.com)
        time.sleep(0.002)

    assert w.ControllerState.BLENDING in seen_states and last.fault == 0
    # The CoM of a standing iCub, in the world frame of the support sole: about 0.53 m up.
    assert 0.4 < com[2] < 0.7, com
    assert info is not None and info.n == 23 and "l_knee" in info.joint_names()
    assert info.names_checksum == w.names_checksum(info.joint_names())
    last = states[-1]
    assert last.n == info.n and last.names_checksum == info.names_checksum
    assert w.ControlMode(last.mode) == w.ControlMode.TORQUE
    assert all(b.header.seq > a.header.seq for a, b in zip(states, states[1:]))
    del events, mode_service


def test_python_requests_control_modes(wbc_bin, procs):
    names = _names("modes")
    procs.start(
        str(wbc_bin / "wbc-plant"), "--duration", "60",
        "--prefix", names.robot, "--controller-prefix", names.controller,
    )
    node = w.create_node("pytest-modes")
    t0 = time.monotonic()
    while True:
        procs.alive_or_fail()
        try:
            client = w.ModeClient(node, names)
            reply = client.request(w.ControlMode.POSITION, timeout=2.0)
            break
        except w.NoServer:
            if time.monotonic() - t0 > WALL_TIMEOUT:
                raise
            time.sleep(0.05)
    assert reply.accepted == 1 and w.ControlMode(reply.mode) == w.ControlMode.POSITION

    # A mode that is not one never leaves Python (the plant's own refusal of such a request,
    # reason UNKNOWN_MODE, is tested from Rust: crates/wbc-plant/tests/hostile.rs).
    with pytest.raises(w.InvalidArgument):
        client.request(7, timeout=2.0)

    reply = client.request(w.ControlMode.IDLE, timeout=2.0)
    assert reply.accepted == 1 and w.ControlMode(reply.mode) == w.ControlMode.IDLE

    # The plant created its services: they describe themselves.
    state = w.joint_state(node, names)
    attrs = w.attributes(state)
    assert attrs.get("wbc.contract") == "1", attrs
    assert attrs.get("wbc.doc") == "docs/channels.md#jointstate"
    rx = w.subscriber(state, "/joints/state:o")
    t0 = time.monotonic()
    while (s := w.latest(rx, w.JointState)) is None or s.mode != w.ControlMode.IDLE:
        assert time.monotonic() - t0 < WALL_TIMEOUT, "the plant never reported idle"
        procs.alive_or_fail()
        time.sleep(0.005)
    assert s.n == 23
