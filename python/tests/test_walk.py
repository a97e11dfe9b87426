"""Walking commands from Python (``{controller}/walk:i``): ``send_walk`` refuses what the
controller would refuse before it opens anything, and a controller on the channel receives
exactly what it sent, each request with a newer sequence than the one before, from Python
or from ``wbc-probe walk`` (the controller takes a request only when its ``header.seq`` is
newer than the last one it took, whoever sent it)."""

import math
import os
import pathlib
import re
import subprocess
import threading
import time

import pytest

import wbc_channels as w

REPO = pathlib.Path(__file__).resolve().parents[2]


def _names(tag):
    base = f"/pywalk{os.getpid()}-{tag}"
    return w.ChannelNames(robot=base + "/icub", controller=base + "/wbc")


def test_walk_kinds_are_the_rust_constants():
    # The layout description has no WALK_* constants (its list predates them): read them from
    # the Rust source of the message instead, so that the two cannot disagree unnoticed.
    source = (REPO / "crates" / "wbc-ipc" / "src" / "msg" / "control.rs").read_text()
    for name in ("WALK_GOAL", "WALK_VELOCITY", "WALK_STOP"):
        m = re.search(rf"pub const {name}: u32 = (\d+);", source)
        assert m is not None, f"{name} not in control.rs"
        assert getattr(w, name) == int(m.group(1)), name


def test_walk_channel_is_under_the_controller_prefix():
    names = w.ChannelNames(robot="/r", controller="/c")
    assert names.service("/walk:i") == "/c/walk:i"


def test_walk_commands_carry_their_kind_and_values():
    r = w.walk_command(goal=(1, -0.5, 1.5))
    assert (r.kind, list(r.values), r._pad, r.header.seq) == (w.WALK_GOAL, [1.0, -0.5, 1.5], 0, 0)
    r = w.walk_command(velocity=[0.1, 0.0, -0.2])
    assert (r.kind, list(r.values)) == (w.WALK_VELOCITY, [0.1, 0.0, -0.2])
    r = w.walk_command(stop=True)
    assert (r.kind, list(r.values)) == (w.WALK_STOP, [0.0, 0.0, 0.0])


@pytest.mark.parametrize(
    "kwargs, reason",
    [
        ({}, "exactly one"),
        ({"stop": False}, "exactly one"),
        ({"goal": (1, 0, 0), "velocity": (0.1, 0, 0)}, "not goal and velocity"),
        ({"goal": (1, 0, 0), "stop": True}, "not goal and stop"),
        ({"velocity": (0.1, 0, 0), "stop": True}, "not velocity and stop"),
        ({"stop": 1}, "True or False"),
        ({"velocity": (0.1, 0)}, "three numbers, got 2"),
        ({"goal": (1, 0, 0, 0)}, "three numbers, got 4"),
        ({"velocity": "0.1,0,0"}, "not a string"),
        ({"velocity": 0.1}, "sequence of three numbers"),
        ({"goal": (1, "0", 0)}, "element 1"),
        ({"goal": (True, 0, 0)}, "element 0"),
        ({"velocity": (math.nan, 0, 0)}, "not finite"),
        ({"velocity": (0, math.inf, 0)}, "not finite"),
        ({"goal": (0, 0, -math.inf)}, "element 2 .* not finite"),
    ],
)
def test_send_walk_refuses_a_bad_command_before_opening_anything(kwargs, reason):
    # node=None: the command is checked before the node is touched, so nothing is created.
    with pytest.raises(w.InvalidArgument, match=reason) as e:
        w.send_walk(None, _names("bad"), **kwargs)
    assert isinstance(e.value, (w.WbcChannelsError, ValueError))


@pytest.mark.parametrize("timeout", [math.nan, math.inf, 0.0, -1.0, "soon"])
def test_send_walk_refuses_a_bad_timeout(timeout):
    with pytest.raises(w.InvalidArgument, match="timeout"):
        w.send_walk(None, _names("timeout"), stop=True, timeout=timeout)


class _FakeController:
    """A controller as the walk channel sees it, in a thread of its own: at the start of each
    tick it takes every pending walk request, at the end it publishes its telemetry
    (seq = tick). With ``tick=False`` it subscribes but never ticks."""

    def __init__(self, names, tick=True):
        self.names, self.tick = names, tick
        self.received, self.error = [], None
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        assert self._ready.wait(10), "the fake controller did not start"
        if self.error is not None:
            raise self.error

    def _run(self):
        try:
            node = w.create_node("pywalk-controller")
            rx = w.subscriber(w.walk_request(node, self.names), "/walk:i")
            tele_tx = w.telemetry(node, self.names).publisher_builder().create()
            self._ready.set()
            k = 1
            while not self._stop.is_set():
                if self.tick:
                    while (r := w.receive(rx, w.WalkRequest)) is not None:
                        self.received.append(r)
                    t = w.Telemetry()
                    t.header.seq, t.header.stamp_ns, t.ticks = k, w.monotonic_ns(), k
                    tele_tx.send_copy(t)
                    k += 1
                time.sleep(0.001)
            tele_tx.delete()
            rx.raw.delete()
        except Exception as e:  # noqa: BLE001 - reported to the test
            self.error = e
            self._ready.set()

    def stop(self):
        self._stop.set()
        self._thread.join(10)
        if self.error is not None:
            raise self.error


def test_a_controller_receives_what_send_walk_sent():
    names = _names("live")
    controller = _FakeController(names)
    try:
        node = w.create_node("pywalk-sender")
        sent = [
            w.send_walk(node, names, velocity=(0.1, 0, 0)),
            w.send_walk(node, names, goal=[-1.0, 0.5, 1.5]),
            w.send_walk(node, names, stop=True),
        ]
    finally:
        controller.stop()
    got = controller.received
    assert len(got) == 3, "the controller read each request before send_walk returned"
    assert [(g.kind, list(g.values)) for g in got] == [
        (w.WALK_VELOCITY, [0.1, 0.0, 0.0]),
        (w.WALK_GOAL, [-1.0, 0.5, 1.5]),
        (w.WALK_STOP, [0.0, 0.0, 0.0]),
    ]
    assert [g.header.seq for g in got] == [s.header.seq for s in sent]
    assert all(b.header.seq > a.header.seq for a, b in zip(got, got[1:]))
    assert all(g._pad == 0 and g.header.stamp_ns > 0 for g in got)


def test_send_walk_without_a_controller_says_so():
    names = _names("none")
    node = w.create_node("pywalk-none")
    with pytest.raises(w.NoController, match=re.escape(names.service("/walk:i"))):
        w.send_walk(node, names, stop=True, timeout=0.2)


def test_send_walk_to_a_controller_that_does_not_tick_is_a_timeout():
    names = _names("stuck")
    controller = _FakeController(names, tick=False)
    try:
        node = w.create_node("pywalk-stuck")
        with pytest.raises(TimeoutError, match="no controller ticked"):
            w.send_walk(node, names, goal=(0.5, 0, 0), timeout=0.3)
    finally:
        controller.stop()


def test_python_and_the_probe_share_one_sequence_rule():
    """``wbc-probe walk`` after ``send_walk`` and ``send_walk`` after ``wbc-probe walk``: each
    request is newer than the one before, so the controller would take every one."""
    directory = pathlib.Path(os.environ.get("WBC_BIN_DIR", REPO / "target" / "ci"))
    probe = directory / "wbc-probe"
    if not probe.is_file():
        pytest.skip(f"no wbc-probe in {directory}: build with `cargo build --profile ci -p wbc-probe`")
    names = _names("probe")
    controller = _FakeController(names)
    try:
        node = w.create_node("pywalk-probe")
        w.send_walk(node, names, velocity=(0.2, 0, 0))
        out = subprocess.run(
            [str(probe), "walk", "--velocity", "0.1,0,0", "--controller-prefix", names.controller, "--wait", "10"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert out.returncode == 0, out.stderr
        w.send_walk(node, names, stop=True)
    finally:
        controller.stop()
    got = controller.received
    assert [g.kind for g in got] == [w.WALK_VELOCITY, w.WALK_VELOCITY, w.WALK_STOP]
    assert list(got[1].values) == [0.1, 0.0, 0.0]
    assert f"(seq {got[1].header.seq})" in out.stdout, out.stdout
    assert got[0].header.seq < got[1].header.seq < got[2].header.seq
