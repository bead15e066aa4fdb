#!/usr/bin/env python3
"""A reference ocean for the sea-ice component, over zenoh (docs/protocol.md).

    python3 examples/python/ocean.py --connect tcp/127.0.0.1:PORT --run-id RUN [--steps 48]

PORT is the endpoint `seaice ice --transport zenoh` prints ("listening: tcp/..."); RUN its
--run-id. The ocean is a template, not a model: an M2 tidal current along the axis of Liaodong
Bay with the sea-surface elevation of a standing wave, a uniform ocean heat flux and the
freezing point, on a 1/30 degree lon/lat grid. Replace `fields_at` with your model's step.

Prints one line per step and, at the end, one JSON line with what the ice sent back.
"""
import math

import numpy as np

from seaice_peer import arguments, lonlat_grid, run_peer, schedule_of

M2 = 2 * math.pi / (12.4206012 * 3600.0)   # rad s-1
AXIS = math.radians(30.0)                  # bay axis, from north towards east (NNE)


def main():
    a = arguments(__doc__)
    a.add_argument("--plane-lat0", type=float, default=39.85,
                   help="latitude of the ice's plane origin (centre of its domain), for the totals")
    a.add_argument("--omit", action="append", default=[], help="leave a field out (a test of the ice's refusal)")
    a.add_argument("--skip-step", type=int, help="never send this step (a test of a lost message)")
    args = a.parse_args()

    # 1/30 degree over the ice's domain (119.5-122.5 E, 38.7-41.0 N); row 0 = south.
    grid = lonlat_grid(119.5, 38.7, 1 / 30, 1 / 30, 91, 70)
    lon = grid["lon0_deg"] + grid["dlon_deg"] * np.arange(grid["nx"])
    lat = grid["lat0_deg"] + grid["dlat_deg"] * np.arange(grid["ny"])
    lon2, lat2 = np.meshgrid(lon, lat)
    # Distance along the bay axis from the mouth (39.0 N, 121.0 E), m.
    s = 6.371e6 * (np.radians(lat2 - 39.0) * math.cos(AXIS)
                   + np.radians(lon2 - 121.0) * math.cos(math.radians(40.0)) * math.sin(AXIS))
    sched = schedule_of(args)
    provides = [f for f in ("u_ocean", "v_ocean", "ssh", "q_ocean", "t_freeze") if f not in args.omit]
    seen = []
    # The ice sends fluxes per unit cell area of its local plane, the equirectangular plane about
    # the centre of its domain (docs/protocol.md, "Grids"): every cell of a lon/lat grid has
    # the area R^2 cos(lat0) dlon dlat there, so these totals are the particles' own.
    cell_m2 = 6.371e6 ** 2 * math.cos(math.radians(args.plane_lat0)) \
        * math.radians(grid["dlon_deg"]) * math.radians(grid["dlat_deg"])
    totals = {"fw_kg": 0.0, "heat_j": 0.0}

    def add(feedback):
        f = {x["name"]: x["data"] for x in feedback["body"]["fields"]}
        seen.append(float(f["ice_concentration"].mean()))
        totals["fw_kg"] += float(f["fw_flux"].sum()) * cell_m2 * args.interval
        totals["heat_j"] += float(f["q_ice_ocean"].sum()) * cell_m2 * args.interval

    def fields_at(k, t, feedback):
        if feedback is not None:
            add(feedback)
        speed = 0.5 * math.cos(M2 * (t - sched.start_s))            # m s-1 along the axis
        ssh = 1.0 * math.sin(M2 * (t - sched.start_s)) * s / 2.5e5  # m, standing wave
        out = {"u_ocean": np.full(s.shape, speed * math.sin(AXIS)),
               "v_ocean": np.full(s.shape, speed * math.cos(AXIS)),
               "ssh": ssh, "q_ocean": np.full(s.shape, 2.0), "t_freeze": np.full(s.shape, 271.42)}
        return {n: out[n] for n in provides}

    def summary(peer):
        add(peer.last_feedback)   # the feedback of the last step came with the last receive
        return {"mean_ice_concentration": seen, "fresh_water_kg": totals["fw_kg"],
                "heat_j": totals["heat_j"]}

    run_peer(args, "ocean", sched, grid, provides, fields_at, summary, skip_step=args.skip_step)


if __name__ == "__main__":
    main()
