"""Prints the controller's CoM and its reference live (run a plant and wbc-controller first).

    python3 python/examples/print_com.py [--robot /icub] [--controller /wbc]
"""

import argparse
import time

import wbc_channels as w

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--robot", default="/icub")
parser.add_argument("--controller", default="/wbc")
args = parser.parse_args()

node = w.create_node("print-com")
rx = w.subscriber(w.telemetry(node, w.ChannelNames(args.robot, args.controller)), "/telemetry:o")
while True:
    t = w.latest(rx, w.Telemetry)  # the newest sample; None when nothing new
    if t is not None:
        state = w.ControllerState(t.controller_state).name.lower()
        print(f"{t.state_sim_time_ns / 1e9:8.3f} s  {state:9}  com {t.com[0]:+.4f} {t.com[1]:+.4f} "
              f"{t.com[2]:+.4f} m  ref y {t.com_ref[1]:+.4f} m  (world: support sole at take-over)")
    time.sleep(0.1)
