#!/usr/bin/env python3
"""A reference atmosphere for the sea-ice component, over zenoh (docs/protocol.md).

    python3 examples/python/atmosphere.py --connect tcp/127.0.0.1:PORT --run-id RUN [--steps 48]

A template, not a model: a cold north wind of 6 m/s turning with the day, a 2 m air
temperature of -15 C with a 3 K daily cycle (coldest at dawn), the specific humidity at 80 %
of saturation over ice, and 30 % cloud, uniform on a 0.25 degree lon/lat grid. Replace
`fields_at` with your model's step.

Prints one line per step and, at the end, one JSON line with what the ice sent back.
"""
import argparse
import json
import math
import sys

import numpy as np

from ocean import parse_time
from seaice_peer import Peer, PeerError, Schedule, lonlat_grid

DAY = 86400.0


def q_sat_ice(t_k, p_pa=101325.0):
    """Saturation specific humidity over ice, kg kg-1 (Magnus, WMO 2008 over ice)."""
    e = 611.2 * math.exp(22.46 * (t_k - 273.15) / (t_k - 0.53))
    return 0.622 * e / (p_pa - 0.378 * e)


def main():
    a = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    a.add_argument("--connect", required=True, help="the ice's zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    a.add_argument("--run-id", required=True)
    a.add_argument("--start", default="2000-01-24T00:40:00Z", help="model time of step 0 (UTC)")
    a.add_argument("--interval", type=float, default=3600.0, help="coupling interval, s")
    a.add_argument("--steps", type=int, default=48, help="steps of the run (the ice's scene decides)")
    a.add_argument("--first-step", type=int, default=0, help="a restarted ice's step")
    a.add_argument("--timeout", type=float, default=60.0, help="longest wait for the ice, s")
    args = a.parse_args()

    grid = lonlat_grid(119.0, 38.5, 0.25, 0.25, 17, 13)   # 119-123 E, 38.5-41.5 N
    shape = (grid["ny"], grid["nx"])
    sched = Schedule(parse_time(args.start), args.interval, args.steps, args.first_step)
    provides = ["u_wind", "v_wind", "t_air", "q_air", "cloud"]
    seen = []

    def fields_at(k, t, feedback):
        if feedback is not None:
            f = {x["name"]: x["data"] for x in feedback["body"]["fields"]}
            seen.append(float(f["t_surface"].mean()))
        hour = (t % DAY) / 3600.0                       # UTC; local time = UTC + 8 h
        turn = math.radians(20.0) * math.sin(2 * math.pi * hour / 24.0)
        t_air = 258.15 - 3.0 * math.cos(2 * math.pi * (hour + 8.0 - 15.0) / 24.0)
        return {"u_wind": np.full(shape, -6.0 * math.sin(turn)),
                "v_wind": np.full(shape, -6.0 * math.cos(turn)),
                "t_air": np.full(shape, t_air),
                "q_air": np.full(shape, 0.8 * q_sat_ice(t_air)),
                "cloud": np.full(shape, 0.3)}

    try:
        peer = Peer.connect(args.connect, args.run_id, "atmosphere", args.timeout)
    except PeerError as e:
        print(f"atmosphere: {e}", file=sys.stderr, flush=True)
        sys.exit(1)
    try:
        fin = peer.run(sched, grid, provides, fields_at, log=lambda m: print(m, flush=True))
        f = {x["name"]: x["data"] for x in peer.last_feedback["body"]["fields"]}
        seen.append(float(f["t_surface"].mean()))
        print(json.dumps({"component": "atmosphere", "steps": sched.steps - sched.first,
                          "finish_step": fin["step"], "finish_time_s": fin["model_time_s"],
                          "mean_t_surface_k": seen}), flush=True)
    except PeerError as e:
        print(f"atmosphere: {e}", file=sys.stderr, flush=True)
        sys.exit(1)
    finally:
        peer.close()


if __name__ == "__main__":
    main()
