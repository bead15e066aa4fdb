"""A forcing peer (ocean or atmosphere) of the sea-ice component over zenoh, written from
docs/protocol.md and docs/wire-format.md alone: the template for coupling one's own model.

    from seaice_peer import Peer, Schedule
    peer = Peer.connect("tcp/127.0.0.1:7447", run="r1", component="ocean")
    peer.run(schedule, grid, provides, fields_at)   # handshake, steps, finish

`fields_at(k, t_k, feedback)` returns {name: numpy array of nx*ny values} for step k;
`feedback` is the ice's decoded message of step k-1 (None at the first step). Every error
is sent to the ice as an Abort first, then raised as PeerError.

Needs eclipse-zenoh (1.x) and numpy from PyPI, and seaice_wire.py (interfaces/python/).
"""
import argparse
import json
import os
import queue
import sys
import threading
import time
from datetime import datetime, timezone

import numpy as np
import zenoh

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "interfaces", "python"))
import seaice_wire as wire  # noqa: E402

PREFIX = "seaice"
# How long a peer that sent Abort stays for the ice to take it (docs/protocol.md, "Abort").
ABORT_LINGER_S = 2.0
# Longest slice of a wait between two looks at the ice's liveliness token.
SLICE_S = 0.2

# The contract's field catalogue: direction -> {name: unit} (docs/wire-format.md, "Fields").
UNITS = {
    "OceanToIce": {"u_ocean": "m s-1", "v_ocean": "m s-1", "ssh": "m", "q_ocean": "W m-2",
                   "sst": "K", "t_freeze": "K"},
    "AtmosphereToIce": {"u_wind": "m s-1", "v_wind": "m s-1", "t_air": "K", "q_air": "kg kg-1",
                        "cloud": "1", "sw_down": "W m-2", "lw_down": "W m-2"},
    "IceToOcean": {"ice_concentration": "1", "tau_x_ice_ocean": "Pa", "tau_y_ice_ocean": "Pa",
                   "q_ice_ocean": "W m-2", "fw_flux": "kg m-2 s-1"},
    "IceToAtmosphere": {"ice_concentration": "1", "t_surface": "K", "albedo": "1",
                        "q_sensible_up": "W m-2", "q_latent_up": "W m-2", "lw_up": "W m-2"},
}
ROLES = {"ocean": ("OceanToIce", "IceToOcean", "to-ocean"),
         "atmosphere": ("AtmosphereToIce", "IceToAtmosphere", "to-atmosphere")}


class PeerError(Exception):
    """Why the peer stopped; `tell_ice` is False when the ice aborted itself or is gone."""

    def __init__(self, what, tell_ice=True):
        super().__init__(what)
        self.tell_ice = tell_ice


class Schedule:
    """Coupling steps k = first .. steps-1 at t_k = start_s + k * interval_s (s since 1970 UTC)."""

    def __init__(self, start_s, interval_s, steps, first=0):
        self.start_s, self.interval_s, self.steps, self.first = start_s, interval_s, steps, first

    def time_of(self, k):
        return self.start_s + k * self.interval_s

    @property
    def end_s(self):
        return self.start_s + self.steps * self.interval_s


def parse_time(s):
    """Seconds since 1970-01-01 UTC of an ISO 8601 time such as 2000-01-24T00:40:00Z."""
    return datetime.fromisoformat(s.replace("Z", "+00:00")).astimezone(timezone.utc).timestamp()


def arguments(doc):
    """The command line every peer takes: the ice's endpoint, the run id, the schedule (which
    must be the ice's scene's) and the longest wait."""
    a = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    a.add_argument("--connect", required=True, help="the ice's zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    a.add_argument("--run-id", required=True)
    a.add_argument("--start", default="2000-01-24T00:40:00Z", help="model time of step 0 (UTC)")
    a.add_argument("--interval", type=float, default=3600.0, help="coupling interval, s")
    a.add_argument("--steps", type=int, default=48, help="steps of the run (the ice's scene decides)")
    a.add_argument("--first-step", type=int, default=0, help="a restarted ice's step")
    a.add_argument("--timeout", type=float, default=60.0, help="longest wait for the ice, s")
    return a


def schedule_of(args):
    """The schedule the command line of `arguments` gives."""
    return Schedule(parse_time(args.start), args.interval, args.steps, args.first_step)


def run_peer(args, component, sched, grid, provides, fields_at, summary, skip_step=None):
    """Connects as `component`, runs the protocol, then prints one JSON line: the steps, the
    ice's Finish and `summary(peer)`. On an error, prints it and exits with status 1."""
    try:
        peer = Peer.connect(args.connect, args.run_id, component, args.timeout)
    except PeerError as e:
        print(f"{component}: {e}", file=sys.stderr, flush=True)
        sys.exit(1)
    try:
        peer.skip_step = skip_step
        fin = peer.run(sched, grid, provides, fields_at, log=lambda m: print(m, flush=True))
        print(json.dumps({"component": component, "steps": sched.steps - sched.first,
                          "finish_step": fin["step"], "finish_time_s": fin["model_time_s"],
                          **summary(peer)}), flush=True)
    except PeerError as e:
        print(f"{component}: {e}", file=sys.stderr, flush=True)
        sys.exit(1)
    finally:
        peer.close()


def lonlat_grid(lon0, lat0, dlon, dlat, nx, ny):
    """A regular lon/lat grid; (lon0, lat0) is the centre of the south-west cell."""
    return {"kind": "LonLat", "lon0_deg": float(lon0), "lat0_deg": float(lat0),
            "dlon_deg": float(dlon), "dlat_deg": float(dlat), "nx": int(nx), "ny": int(ny)}


class Peer:
    """One component's zenoh session for one run, speaking the coupling protocol."""

    def __init__(self, session, run, component, timeout_s):
        if component not in ROLES:
            raise ValueError(f"component {component!r}: this template plays ocean or atmosphere")
        self.session, self.run_id, self.me, self.timeout_s = session, run, component, timeout_s
        # Fault injection for tests: a step whose forcing is never sent (a lost message).
        self.skip_step = None
        # The ice's feedback of the last step exchanged (decoded message).
        self.last_feedback = None
        self.provides_dir, self.feedback_dir, feedback_stream = ROLES[component]
        # 1. Liveliness: the ice watches seaice/<run>/<component>/alive to tell a dead peer.
        self._alive = session.liveliness().declare_token(self.key(component, "alive"))
        # The ice's own token: seen alive, then gone = the ice died.
        self.ice_state = "unknown"
        self._ice_lock = threading.Lock()
        self._ice_watch = session.liveliness().declare_subscriber(
            self.key("ice", "alive"), self._on_ice_token, history=True)
        # 2. Subscriptions, each with its liveliness token <key>/subscriber/<id> (the ice
        #    counts them before it publishes).
        self._tokens = []
        self.ice_handshake = self._subscribe(self.key("ice", "handshake"))
        self.feedback = self._subscribe(self.key("ice", feedback_stream))
        self.ice_control = self._subscribe(self.key("ice", "control"))
        # 3. Publishers: reliable, blocking congestion control (the default, Drop, loses large
        #    messages when the link is busy).
        self.pubs = {s: session.declare_publisher(
            self.key(component, s),
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE) for s in ("handshake", "to-ice", "control")}

    @classmethod
    def connect(cls, endpoint, run, component, timeout_s=60.0):
        """Client mode, connected to the ice's printed endpoint; no scouting."""
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        # Keep trying for up to the timeout (the ice may start after this process).
        conf.insert_json5("connect/timeout_ms", str(int(timeout_s * 1000)))
        conf.insert_json5("connect/retry", "{period_init_ms: 50, period_max_ms: 1000, period_increase_factor: 2}")
        try:
            session = zenoh.open(conf)
        except zenoh.ZError as e:
            raise PeerError(f"cannot reach the ice at {endpoint} within {timeout_s} s: {e}",
                            tell_ice=False)
        return cls(session, run, component, timeout_s)

    def close(self):
        self.session.close()

    def key(self, producer, stream):
        return f"{PREFIX}/{self.run_id}/{producer}/{stream}"

    def _on_ice_token(self, sample):
        with self._ice_lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.ice_state = "alive"
            elif self.ice_state == "alive":
                self.ice_state = "gone"

    def _subscribe(self, key):
        q = queue.Queue()
        sub = self.session.declare_subscriber(key, lambda s: q.put(s.payload.to_bytes()))
        self._tokens.append(self.session.liveliness().declare_token(
            f"{key}/subscriber/{self.session.zid()}-{len(self._tokens)}"))
        return (key, q, sub)

    # --- waits -------------------------------------------------------------------------

    def _check_ice(self, what):
        if self.ice_state == "gone":
            raise PeerError(f"the ice process is gone (waiting for {what})", tell_ice=False)

    def wait_for_ice_subscribers(self):
        """Until the ice subscribes to each of this peer's topics (what is put before is lost)."""
        deadline = time.monotonic() + self.timeout_s
        for stream in self.pubs:
            tokens = f"{self.key(self.me, stream)}/subscriber/*"
            while True:
                self._check_ice(f"the ice's subscriber of {self.key(self.me, stream)}")
                replies = list(self.session.liveliness().get(tokens, timeout=0.5))
                if any(r.ok is not None for r in replies):
                    break
                if time.monotonic() > deadline:
                    raise PeerError(f"no subscriber of {self.key(self.me, stream)} after "
                                    f"{self.timeout_s} s: is the ice running with run id "
                                    f"{self.run_id!r}?")
                time.sleep(0.01)

    def receive(self, subs, what):
        """The next message on any of `subs` (the control stream last), decoded and checked to
        belong on its topic; raises PeerError on a timeout, the ice's death or its Abort."""
        deadline = time.monotonic() + self.timeout_s
        while True:
            for key, q, _ in subs:
                try:
                    raw = q.get_nowait()
                except queue.Empty:
                    continue
                try:
                    msg = wire.decode(raw)
                except ValueError as e:
                    raise PeerError(f"bad message on {key} (waiting for {what}): {e}")
                h = msg["header"]
                if h["run"] != self.run_id or h["producer"] != "ice":
                    raise PeerError(f"message of {h['producer']}/{h['run']} on {key}")
                if msg["kind"] == "Control" and msg["body"]["control"] == "Abort":
                    raise PeerError(f"the ice aborted the run: {msg['body']['reason']}",
                                    tell_ice=False)
                if msg["kind"] == "Control" and msg["body"]["control"] == "StepDone":
                    continue  # reserved: never sent, ignored
                return key, msg
            self._check_ice(what)
            if time.monotonic() > deadline:
                raise PeerError(f"nothing from the ice within {self.timeout_s} s (waiting for {what})")
            time.sleep(0.001)

    # --- sending -------------------------------------------------------------------------

    def send(self, stream, step, t, kind, body):
        msg = {"header": {"run": self.run_id, "producer": self.me, "step": step,
                          "model_time_s": float(t)}, "kind": kind, "body": body}
        self.pubs[stream].put(wire.encode(msg))

    def abort(self, step, t, reason):
        """Control::Abort with the reason (at most 4096 bytes), then linger for the ice to take it."""
        self.send("control", step, t, "Control",
                  {"control": "Abort", "reason": reason.encode()[:4096].decode(errors="ignore")})
        deadline = time.monotonic() + ABORT_LINGER_S
        while self.ice_state == "alive" and time.monotonic() < deadline:
            time.sleep(0.01)

    # --- the protocol --------------------------------------------------------------------

    def run(self, sched, grid, provides, fields_at, log=print):
        """Handshake, steps sched.first .. sched.steps-1, Finish. Returns the ice's Finish header."""
        at = (sched.first, sched.time_of(sched.first))
        try:
            return self._run(sched, grid, provides, fields_at, log, at)
        except PeerError as e:
            if e.tell_ice:
                self.abort(*self._at, str(e))
            raise

    def _run(self, sched, grid, provides, fields_at, log, at):
        self._at = at
        units = UNITS[self.provides_dir]
        for name in provides:
            if name not in units:
                raise PeerError(f"{name!r} is not a {self.provides_dir} field of the catalogue")
        needs = [{"direction": self.feedback_dir, "name": n, "unit": u}
                 for n, u in UNITS[self.feedback_dir].items()]
        self.wait_for_ice_subscribers()
        # Handshake: header step = the first step exchanged (0, or K on a restart).
        self.send("handshake", sched.first, sched.time_of(sched.first), "Handshake", {
            "provides": [{"direction": self.provides_dir, "name": n, "unit": units[n]}
                         for n in provides],
            "needs": needs, "grid": grid, "coupling_interval_s": float(sched.interval_s),
            "start_time_s": float(sched.start_s), "end_time_s": float(sched.end_s)})
        _, hs = self.receive([self.ice_handshake, self.ice_control], "the ice's handshake")
        if hs["kind"] != "Handshake":
            raise PeerError(f"expected the ice's handshake, got {hs['kind']}")
        if hs["header"]["step"] != sched.first:
            raise PeerError(f"the ice starts at step {hs['header']['step']}; this {self.me} "
                            f"starts at step {sched.first}")
        for spec in hs["body"]["needs"]:
            if spec["direction"] == self.provides_dir and spec["name"] not in provides:
                raise PeerError(f"the ice needs {spec['name']!r}, which this {self.me} does not provide")
        log(f"{self.me}: handshake done; the ice needs "
            + ", ".join(s["name"] for s in hs["body"]["needs"] if s["direction"] == self.provides_dir))
        gid = wire.grid_id(grid)
        feedback = None
        n = grid["nx"] * grid["ny"]
        for k in range(sched.first, sched.steps):
            t_k = sched.time_of(k)
            self._at = (k, t_k)
            values = fields_at(k, t_k, feedback)
            if k == self.skip_step:
                log(f"{self.me}: step {k} NOT sent (--skip-step)")
                continue
            fields = []
            for name, data in values.items():
                data = np.ascontiguousarray(data, dtype="<f8").reshape(-1)
                if data.size != n:
                    raise PeerError(f"field {name!r} has {data.size} values; the grid has {n}")
                fields.append({"name": name, "unit": units[name], "data": data})
            self.send("to-ice", k, t_k, self.provides_dir, {"grid": grid, "fields": fields})
            _, feedback = self.receive([self.feedback, self.ice_control], f"the ice's feedback of step {k}")
            h = feedback["header"]
            if feedback["kind"] != self.feedback_dir:
                raise PeerError(f"step {k}: expected {self.feedback_dir}, got {feedback['kind']}")
            if h["step"] != k or h["model_time_s"] != t_k or h["grid_id"] != gid:
                raise PeerError(f"step {k}: the ice's feedback is of step {h['step']} at "
                                f"{h['model_time_s']} s on grid {h['grid_id']:#x} (expected "
                                f"{t_k} s on {gid:#x})")
            self.last_feedback = feedback
        # Finish: step N (one past the last) at the end time; the ice answers with its own.
        self._at = (sched.steps, sched.end_s)
        self.send("control", sched.steps, sched.end_s, "Control", {"control": "Finish"})
        _, fin = self.receive([self.ice_control], "the ice's Finish")
        if fin["kind"] != "Control" or fin["body"]["control"] != "Finish":
            raise PeerError(f"expected the ice's Finish, got {fin['kind']}")
        return fin["header"]
