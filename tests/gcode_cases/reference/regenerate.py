"""Regenerate ``<case>.expected.json`` from LinuxCNC for every ``*.ngc`` here.

Not a test: run it by hand where LinuxCNC is installed (Debian: ``apt-get install
linuxcnc-uspace``), with the system Python that has LinuxCNC's ``gcode`` module::

    /usr/bin/python3 tests/gcode_cases/reference/regenerate.py

LinuxCNC's ``gcode.parse`` runs its rs274ngc interpreter and calls back
``straight_traverse``, ``straight_feed``, ``arc_feed`` and ``dwell`` with full double
precision; ``linuxcnc_moves`` turns them into machine coordinates in mm (adding the
offsets LinuxCNC announces), with the source line of each call, so that
``tests/test_gcode_reference.py`` can compare to 1e-9 mm without LinuxCNC. (rs274's
printed canon has only four decimals.)
"""

import json
import sys
from pathlib import Path

import gcode  # LinuxCNC's module, not jounce's: run with the system Python

sys.path.insert(0, str(Path(__file__).resolve().parent))
from linuxcnc_moves import moves  # noqa: E402

HERE = Path(__file__).resolve().parent


def main():
    for path in sorted(HERE.glob("*.ngc")):
        result, events = moves(str(path))
        if result > gcode.MIN_ERROR:
            sys.exit(f"{path}: LinuxCNC error {result}")
        out = path.with_suffix(".expected.json")
        with open(out, "w") as handle:
            handle.write('{"generator": %s,\n "program": %s,\n "events": [\n' % (
                json.dumps("LinuxCNC 2.9.0~pre1 (Debian linuxcnc-uspace) gcode.parse, "
                           "machine coordinates, inches times 25.4"), json.dumps(path.name)))
            handle.write(",\n".join("  " + json.dumps(e) for e in events))
            handle.write("\n ]}\n")
        print(f"{out.name}: {len(events)} moves")


if __name__ == "__main__":
    main()
