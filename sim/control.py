"""Local control channel of ``diflux sim``: a line protocol on 127.0.0.1 (TCP).

Commands (one per line, answers one line; angles in degrees, times POSIX s)::

    pose                    -> {"hz": .., "v": .., "face": "left", "settled": true}
    pose HZ V               -> the same after turning the telescope
    truth [T]               -> {"D_deg", "I_deg", "F", "x", "y", "z", "base_values", ...}
    mark                    -> {"mark_azimuth": .., "hz_mark_left": ..}
    fault NAME KIND [ARG]   -> {"ok": true}; KIND: garbage N | partial | broken | stall S |
                               vanish S (serial) or exception CODE | no_response S | refuse S
    help

Errors answer ``{"error": "..."}``; the connection stays open.
"""

from __future__ import annotations

import json
import socketserver
import threading
import time

from diflux.sim.faults import ModbusFaults, SerialFaults


def handle_command(sim, line: str) -> dict:
    """Execute one control command on a :class:`~diflux.sim.setup.SimulatedSetup`."""
    parts = line.split()
    if not parts:
        return {"error": "empty command (try 'help')"}
    cmd, args = parts[0].lower(), parts[1:]
    try:
        if cmd == "help":
            return {"commands": ["pose [HZ V]", "truth [T]", "mark", "fault NAME KIND [ARG]"]}
        if cmd == "pose":
            if len(args) == 2:
                sim.set_pose(float(args[0]), float(args[1]))
            elif args:
                return {"error": "usage: pose HZ V (degrees)"}
            p = sim.pose()
            return {"hz": p.hz, "v": p.v, "face": p.face, "settled": sim.settled()}
        if cmd == "mark":
            return {"mark_azimuth": sim.mark_azimuth, "hz_mark_left": sim.hz_mark_left}
        if cmd == "truth":
            t = float(args[0]) if args else time.time()
            st = sim.truth(t)
            return {
                "t": t,
                "D_deg": st.D_deg,
                "I_deg": st.I_deg,
                "F": st.F,
                "x": st.x,
                "y": st.y,
                "z": st.z,
                "fluxgate": sim.true_fluxgate(t),
                "scalar": sim.true_scalar(t),
                "base_values": sim.base_values(t),
                "parameters": sim.parameters(),
            }
        if cmd == "fault":
            return _fault(sim, args)
    except ValueError as err:
        return {"error": f"bad argument: {err}"}
    return {"error": f"unknown command {cmd!r} (try 'help')"}


def _fault(sim, args: list[str]) -> dict:
    if len(args) < 2:
        return {"error": "usage: fault NAME KIND [ARG]"}
    name, kind, rest = args[0], args[1], args[2:]
    faults = sim.faults.get(name)
    if faults is None:
        return {"error": f"no simulated instrument {name!r} ({', '.join(sim.faults)})"}
    arg = float(rest[0]) if rest else None
    if isinstance(faults, SerialFaults):
        table = {
            "garbage": lambda: faults.garbage(int(arg or 64)),
            "partial": lambda: faults.partial(int(arg or 1)),
            "broken": lambda: faults.broken(int(arg or 1)),
            "stall": lambda: faults.stall(arg or 3.0),
            "vanish": lambda: faults.vanish(arg or 3.0),
        }
    else:
        assert isinstance(faults, ModbusFaults)
        table = {
            "exception": lambda: faults.exception(int(arg or 4)),
            "no_response": lambda: faults.no_response(arg or 3.0),
            "refuse": lambda: faults.refuse(arg or 3.0),
        }
    if kind not in table:
        return {"error": f"unknown fault {kind!r} for {name} ({', '.join(table)})"}
    table[kind]()
    return {"ok": True}


class ControlServer:
    """Serve :func:`handle_command` on ``host:port`` (0 = free port) in a daemon thread."""

    def __init__(self, sim, host: str = "127.0.0.1", port: int = 0):
        sim_ref = sim

        class Handler(socketserver.StreamRequestHandler):
            def handle(self):
                for raw in self.rfile:
                    text = raw.decode("utf-8", "replace").strip()
                    if text.lower() in ("quit", "exit"):
                        return
                    answer = handle_command(sim_ref, text)
                    self.wfile.write((json.dumps(answer) + "\n").encode())

        class Server(socketserver.ThreadingTCPServer):
            allow_reuse_address = True
            daemon_threads = True

        self.server = Server((host, port), Handler)
        self.host, self.port = self.server.server_address[:2]
        self._thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def start(self) -> ControlServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(timeout=2.0)
