"""LinuxCNC's own moves for G-code programs, at double precision, as JSON on stdout.

Not a test: a helper run with the system Python that has LinuxCNC's ``gcode`` module
(Debian: ``apt-get install linuxcnc-uspace``)::

    /usr/bin/python3 tests/gcode_cases/reference/linuxcnc_moves.py PROGRAM...

For each program it prints one JSON line ``{"program": path, "result": code, "events":
[...]}``. LinuxCNC's ``gcode.parse`` runs its rs274ngc interpreter and calls back
``straight_traverse``, ``straight_feed``, ``arc_feed`` and ``dwell`` in inches and
program coordinates; this adds the offsets it announces (``set_g5x_offset``,
``set_g92_offset``, ``tool_offset``) and multiplies by 25.4, so that events are in mm and
machine coordinates, as jounce's segments are; feed events carry the feed in force
(``set_feed_rate``, converted to mm/s). ``result`` above ``gcode.MIN_ERROR`` is an
error. (This build of the module crashes on tool changes and tool table lookups --
``T``/``M6``/``G43 H`` -- so callers leave those out of what they send it.)
"""

import json
import sys
import tempfile

import gcode  # LinuxCNC's module, not jounce's: run with the system Python

PLANES = {1: 17, 2: 19, 3: 18}  # CANON_PLANE_XY, _YZ, _XZ
AXES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}
MM = 25.4


class Canon:
    """The callbacks ``gcode.parse`` needs; records the moves in machine mm."""

    def __init__(self, parameter_file):
        self.events = []
        self.line = 0
        self.plane = 17
        self.parameter_file = parameter_file
        self.g5x = [0.0, 0.0, 0.0]
        self.g92 = [0.0, 0.0, 0.0]
        self.tool = [0.0, 0.0, 0.0]
        self.feed = 0.0

    def __getattr__(self, name):  # every other canon call: ignored
        return lambda *args, **kwargs: None

    def _machine(self, xyz):
        return [(v + a + b + c) * MM for v, a, b, c in zip(xyz, self.g5x, self.g92, self.tool)]

    def next_line(self, state):
        self.line = state.sequence_number

    def set_feed_rate(self, rate):
        self.feed = rate * MM / 60.0  # inch/min to mm/s

    def set_plane(self, plane):
        self.plane = PLANES[plane]

    def set_g5x_offset(self, index, x, y, z, *rest):
        self.g5x = [x, y, z]

    def set_g92_offset(self, x, y, z, *rest):
        self.g92 = [x, y, z]

    def tool_offset(self, x, y, z, *rest):
        self.tool = [x, y, z]

    def straight_traverse(self, *args):
        self.events.append({"kind": "rapid", "line": self.line,
                            "end": self._machine(args[:3])})

    def straight_feed(self, *args):
        self.events.append({"kind": "feed", "line": self.line,
                            "end": self._machine(args[:3]), "feed": self.feed})

    def arc_feed(self, e1, e2, c1, c2, rotation, normal, *rest):
        p, q, n = AXES[self.plane]
        off = [a + b + c for a, b, c in zip(self.g5x, self.g92, self.tool)]
        self.events.append({
            "kind": "arc", "line": self.line, "plane": self.plane,
            "end12": [(e1 + off[p]) * MM, (e2 + off[q]) * MM],
            "centre12": [(c1 + off[p]) * MM, (c2 + off[q]) * MM],
            "rotation": rotation, "end_normal": (normal + off[n]) * MM, "feed": self.feed})

    def dwell(self, seconds):
        self.events.append({"kind": "dwell", "line": self.line, "seconds": seconds})

    def get_external_length_units(self):
        return 1.0

    def get_external_angular_units(self):
        return 1.0

    def get_axis_mask(self):
        return 0x7

    def get_block_delete(self):
        return False

    def get_tool(self, index):
        return (-1,) + (0.0,) * 12 + (0,)


def moves(path: str) -> tuple[int, list]:
    with tempfile.NamedTemporaryFile(suffix=".var") as parameters:
        canon = Canon(parameters.name)
        result, _ = gcode.parse(path, canon, ["G21"], "")
    return result, canon.events


def main():
    for path in sys.argv[1:]:
        result, events = moves(path)
        print(json.dumps({"program": path, "result": result, "min_error": gcode.MIN_ERROR,
                          "events": events}), flush=True)


if __name__ == "__main__":
    main()
