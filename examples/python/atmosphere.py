#!/usr/bin/env python3
"""A reference atmosphere for the sea-ice component, over zenoh (docs/protocol.md).

    python3 examples/python/atmosphere.py --connect tcp/127.0.0.1:PORT --run-id RUN [--steps 48]

A template, not a model: a cold north wind of 6 m/s turning with the day, a 2 m air
temperature of -15 C with a 3 K daily cycle (coldest at dawn), the specific humidity at 80 %
of saturation over ice, and 30 % cloud, uniform on a 0.25 degree lon/lat grid. Replace
`fields_at` with your model's step.

Prints one line per step and, at the end, one JSON line with what the ice sent back.
"""
import math

import numpy as np

from seaice_peer import arguments, lonlat_grid, run_peer, schedule_of

DAY = 86400.0


def q_sat_ice(t_k, p_pa=101325.0):
    """Saturation specific humidity over ice, kg kg-1 (Magnus, WMO 2008 over ice)."""
    e = 611.2 * math.exp(22.46 * (t_k - 273.15) / (t_k - 0.53))
    return 0.622 * e / (p_pa - 0.378 * e)


def main():
    args = arguments(__doc__).parse_args()

    grid = lonlat_grid(119.0, 38.5, 0.25, 0.25, 17, 13)   # 119-123 E, 38.5-41.5 N
    shape = (grid["ny"], grid["nx"])
    sched = schedule_of(args)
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

    def summary(peer):
        f = {x["name"]: x["data"] for x in peer.last_feedback["body"]["fields"]}
        seen.append(float(f["t_surface"].mean()))
        return {"mean_t_surface_k": seen}

    run_peer(args, "atmosphere", sched, grid, provides, fields_at, summary)


if __name__ == "__main__":
    main()
