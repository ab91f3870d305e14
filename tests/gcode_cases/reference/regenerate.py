"""Regenerate ``<case>.expected.json`` from LinuxCNC for every ``*.ngc`` here.

Not a test: run it by hand where LinuxCNC is installed (Debian: ``apt-get install
linuxcnc-uspace``), with the system Python that has LinuxCNC's ``gcode`` module::

    /usr/bin/python3 tests/gcode_cases/reference/regenerate.py

LinuxCNC's ``gcode.parse`` runs its rs274ngc interpreter and calls back
``straight_traverse``, ``straight_feed``, ``arc_feed`` and ``dwell`` with full double
precision, in inches; the files store those values times 25.4 (mm), with the source line
of each call, so that ``tests/test_gcode_reference.py`` can compare to 1e-9 mm without
LinuxCNC. (rs274's printed canon has only four decimals.)
"""

import json
import sys
import tempfile
from pathlib import Path

import gcode  # LinuxCNC's module, not jounce's: run with the system Python

HERE = Path(__file__).resolve().parent
PLANES = {1: 17, 2: 19, 3: 18}  # CANON_PLANE_XY, _YZ, _XZ
MM = 25.4


class Canon:
    """The callbacks ``gcode.parse`` needs; records the moves."""

    def __init__(self, parameter_file):
        self.events = []
        self.line = 0
        self.plane = 1
        self.parameter_file = parameter_file

    def __getattr__(self, name):  # every other canon call: ignored
        return lambda *args, **kwargs: None

    def next_line(self, state):
        self.line = state.sequence_number

    def set_plane(self, plane):
        self.plane = plane

    def straight_traverse(self, *args):
        self.events.append({"kind": "rapid", "line": self.line,
                            "end": [v * MM for v in args[:3]]})

    def straight_feed(self, *args):
        self.events.append({"kind": "feed", "line": self.line,
                            "end": [v * MM for v in args[:3]]})

    def arc_feed(self, e1, e2, c1, c2, rotation, normal, *rest):
        self.events.append({"kind": "arc", "line": self.line, "plane": PLANES[self.plane],
                            "end12": [e1 * MM, e2 * MM], "centre12": [c1 * MM, c2 * MM],
                            "rotation": rotation, "end_normal": normal * MM})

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


def main():
    with tempfile.NamedTemporaryFile(suffix=".var") as parameters:
        for path in sorted(HERE.glob("*.ngc")):
            canon = Canon(parameters.name)
            result, _ = gcode.parse(str(path), canon, ["G21"], "")
            if result > gcode.MIN_ERROR:
                sys.exit(f"{path}: LinuxCNC error {result}")
            out = path.with_suffix(".expected.json")
            with open(out, "w") as handle:
                handle.write('{"generator": %s,\n "program": %s,\n "events": [\n' % (
                    json.dumps("LinuxCNC 2.9.0~pre1 (Debian linuxcnc-uspace) gcode.parse, "
                               "inches times 25.4"), json.dumps(path.name)))
                handle.write(",\n".join("  " + json.dumps(e) for e in canon.events))
                handle.write("\n ]}\n")
            print(f"{out.name}: {len(canon.events)} moves")


if __name__ == "__main__":
    main()
