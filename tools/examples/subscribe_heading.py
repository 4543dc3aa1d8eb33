#!/usr/bin/env python3
"""The smallest magheadd subscriber: prints each heading message, one line per message.

Run it from the top of the source tree, after a build (which generates the Python types):

    pip install lcm                         # LCM's Python binding (Debian packages none)
    PYTHONPATH=build/lcmtypes/python python3 tools/examples/subscribe_heading.py

Options: --lcm-url URL (default: magheadd's, multicast that stays on this host), --channel NAME
(default MAGHEAD_HEADING; another prefix for a second daemon), --count N (stop after N messages).
"""
import argparse
import select
import struct
import sys

import lcm
from maghead import heading_t

STAGES = {heading_t.STAGE_ALIGNING: "aligning", heading_t.STAGE_CALIBRATING: "calibrating",
          heading_t.STAGE_HEADING: "heading"}
MAG_STATUS = {heading_t.MAG_USED: "used", heading_t.MAG_ABSENT: "absent",
              heading_t.MAG_REJECTED_NORM: "rejected: norm", heading_t.MAG_REJECTED_DIP: "rejected: dip",
              heading_t.MAG_REJECTED_INNOVATION: "rejected: innovation",
              heading_t.MAG_RECOVERING: "recovering",
              heading_t.MAG_WITHHELD: "withheld: the GNSS course leads"}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lcm-url", default="udpm://239.255.76.67:7667?ttl=0")
    parser.add_argument("--channel", default="MAGHEAD_HEADING")
    parser.add_argument("--count", type=int, default=0, help="stop after N messages (0: never)")
    args = parser.parse_args()

    received = 0

    def on_heading(channel, data):
        nonlocal received
        try:
            h = heading_t.decode(data)
        except (ValueError, struct.error):
            # Anyone on the bus can send bytes on this channel: skip what is not a heading_t.
            print(f"skipped a malformed message of {len(data)} bytes on {channel}", file=sys.stderr)
            return
        received += 1
        print(f"t {h.device_time_us * 1e-6:10.3f} s  heading {h.heading_true_deg:6.2f} deg true "
              f"({h.heading_magnetic_deg:6.2f} magnetic) +- {h.heading_std_deg:4.2f}  "
              f"roll {h.roll_deg:6.2f}  pitch {h.pitch_deg:6.2f}  "
              f"{'static' if h.is_static else 'moving'}  stage {STAGES.get(h.stage, h.stage)}  "
              f"mag {MAG_STATUS.get(h.mag_status, h.mag_status)}", flush=True)

    lc = lcm.LCM(args.lcm_url)
    lc.subscribe(args.channel, on_heading)
    print(f"listening on {args.channel} at {args.lcm_url}", flush=True)
    try:
        while args.count == 0 or received < args.count:
            # select with a timeout keeps Ctrl-C responsive.
            ready, _, _ = select.select([lc.fileno()], [], [], 0.5)
            if ready:
                lc.handle()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
