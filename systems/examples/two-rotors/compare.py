"""Runs two-rotors under fmpy's SSP runner and under `proper run` (Jacobi), checks that
they agree and prints the wall-time ratio.

    python compare.py --fmu PATH/Rotor.fmu --proper PATH/proper [--stop-time 10] [--step 1e-3] [--tol 1e-12]

fmpy's runner starts every connector at 0 and labels each row with the time at the start
of the step whose results it holds; the system is chosen so the initial outputs are 0,
and rows are compared at the same end-of-step time. Exit 0 when the largest difference
is within --tol.
"""
import argparse, csv, os, shutil, subprocess, sys, tempfile, time, zipfile

from fmpy.ssp.simulation import simulate_ssp

HERE = os.path.dirname(os.path.abspath(__file__))


class Parameter:
    def __init__(self, name, value):
        self.name, self.value = name, value


class ParameterSet:
    def __init__(self, parameters):
        self.parameters = parameters


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fmu", required=True)
    ap.add_argument("--proper", required=True)
    ap.add_argument("--stop-time", type=float, default=10.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--tol", type=float, default=1e-12)
    a = ap.parse_args()
    work = tempfile.mkdtemp(prefix="two-rotors-")
    try:
        ssp = os.path.join(work, "two-rotors.ssp")
        with zipfile.ZipFile(ssp, "w") as z:
            z.write(os.path.join(HERE, "two-rotors.ssd"), "SystemStructure.ssd")
            z.write(a.fmu, "resources/Rotor.fmu")
        params = ParameterSet([Parameter("R1.torque", 1.0), Parameter("R1.J", 0.5), Parameter("R1.b", 0.5),
                               Parameter("R2.J", 1.0), Parameter("R2.b", 0.25)])
        t0 = time.perf_counter()
        rows = simulate_ssp(ssp, stop_time=a.stop_time, step_size=a.step, parameter_set=params)
        fmpy_wall = time.perf_counter() - t0
        names = rows.dtype.names
        i1, i2 = names.index("R1.speed"), names.index("R2.speed")
        fmpy_rows = [(float(r[0]) + a.step, float(r[i1]), float(r[i2])) for r in rows]

        out = os.path.join(work, "out")
        system = os.path.join(work, "system.toml")
        with open(os.path.join(HERE, "system.toml")) as f:
            text = f.read().replace("../../../target/fmus/Rotor.fmu", os.path.abspath(a.fmu).replace("\\", "/"))
        with open(system, "w") as f:
            f.write(text)
        t0 = time.perf_counter()
        subprocess.run([a.proper, "run", system, "--out", out, "--stop-time", repr(a.stop_time), "--step", repr(a.step), "-q"], check=True)
        proper_wall = time.perf_counter() - t0
        with open(os.path.join(out, "results.csv")) as f:
            r = csv.reader(f)
            header = next(r)
            j1, j2 = header.index("R1.speed"), header.index("R2.speed")
            proper_rows = [(float(x[0]), float(x[j1]), float(x[j2])) for x in r][1:]

        n = min(len(fmpy_rows), len(proper_rows))
        worst = max(max(abs(p[1] - q[1]), abs(p[2] - q[2])) for p, q in zip(fmpy_rows[:n], proper_rows[:n]))
        tworst = max(abs(p[0] - q[0]) for p, q in zip(fmpy_rows[:n], proper_rows[:n]))
        print(f"rows: fmpy {len(fmpy_rows)}, proper {len(proper_rows)}; max |difference| {worst:.3e} (time grid {tworst:.1e})")
        import json
        with open(os.path.join(out, "summary.json")) as f:
            run_wall = json.load(f)["wall_time_s"]
        print(f"wall time: fmpy simulate_ssp {fmpy_wall:.3f} s; proper process {proper_wall:.3f} s (start-up, FMU extraction, "
              f"CSV writing included), its run {run_wall:.3f} s")
        print(f"ratio fmpy/proper = {fmpy_wall / proper_wall:.1f} (process), {fmpy_wall / run_wall:.1f} (run)")
        ok = worst <= a.tol and abs(len(fmpy_rows) - len(proper_rows)) <= 1
        print("agree" if ok else "DISAGREE")
        return 0 if ok else 1
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
