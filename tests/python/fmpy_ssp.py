"""Runs an SSP with fmpy's SSP runner (`fmpy.ssp.simulation.simulate_ssp`) and writes
chosen connectors to a CSV, for the cross-check of cli/tests/ssp.rs.

    python fmpy_ssp.py SYSTEM.ssp STOP_TIME STEP OUT.csv CONNECTOR [CONNECTOR ...]

Columns: `time` as fmpy labels its rows (the start of each step; the values in the row
are those after the step), then each `Component.connector`, in shortest round-trip form.
The package's parameter sets are applied as `systems/examples/fmpy_ssp.py` (the README's
recipe) applies them: fmpy's runner does not read them itself.
"""
import os
import sys

from fmpy.ssp.simulation import simulate_ssp

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "systems", "examples"))
from fmpy_ssp import ssp_parameters  # noqa: E402


def main():
    ssp, stop, step, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
    names = sys.argv[5:]
    rows = simulate_ssp(ssp, stop_time=stop, step_size=step, parameter_set=ssp_parameters(ssp))
    with open(out, "w") as f:
        f.write(",".join(["time"] + names) + "\n")
        for row in rows:
            f.write(",".join(repr(float(row[n])) for n in ["time"] + names) + "\n")


if __name__ == "__main__":
    main()
