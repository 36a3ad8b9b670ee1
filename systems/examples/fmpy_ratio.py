"""Wall-time ratio of fmpy's SSP runner to `proper run` on the same system.

    python systems/examples/fmpy_ratio.py --system systems/class6-truck/system.toml \
        --proper target/release/proper [--stop-time 100] [--step 1e-3]

Translates the system file into an SSP (units, connections, bonds as their two
connections, tables as system inputs), runs it with `fmpy.ssp.simulation.simulate_ssp`
(a Jacobi-type loop) and with `proper run --algorithm jacobi`, and prints both wall
times and the ratio. fmpy's runner starts every connector at 0 (proper propagates the
initial values) and feeds system inputs one step late, so the trajectories differ a
little; this measures speed, the two-rotors example checks agreement.
"""
import argparse, csv, json, os, shutil, subprocess, sys, tempfile, time, tomllib, zipfile
import xml.etree.ElementTree as ET

from fmpy.ssp.simulation import simulate_ssp


class Parameter:
    def __init__(self, name, value):
        self.name, self.value = name, value


class ParameterSet:
    def __init__(self, parameters):
        self.parameters = parameters


def ports_of(fmu):
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    ports = {}
    for tool in root.iter("Tool"):
        if tool.get("name") == "proper":
            for p in tool.iter("Port"):
                ports[p.get("name")] = p.attrib
    return ports


def table_function(path):
    with open(path) as f:
        r = csv.reader(f)
        header = next(r)
        rows = [[float(x) for x in row] for row in r]
    cols = {}
    for j, name in enumerate(header[1:], start=1):
        ts = [row[0] for row in rows]
        vs = [row[j] for row in rows]

        def f(t, ts=ts, vs=vs):
            if t <= ts[0]:
                return vs[0]
            for i in range(1, len(ts)):
                if t <= ts[i]:
                    return vs[i - 1] + (vs[i] - vs[i - 1]) * (t - ts[i - 1]) / (ts[i] - ts[i - 1])
            return vs[-1]

        cols[name] = f
    return cols


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--system", required=True)
    ap.add_argument("--proper", required=True)
    ap.add_argument("--stop-time", type=float)
    ap.add_argument("--step", type=float)
    a = ap.parse_args()
    base = os.path.dirname(os.path.abspath(a.system))
    with open(a.system, "rb") as f:
        spec = tomllib.load(f)
    ex = spec.get("experiment", {})
    stop = a.stop_time or ex.get("stop_time", 1.0)
    step = a.step or ex.get("step", 1e-3)
    units = {u["name"]: u for u in spec.get("units", [])}
    fmu_path = {n: os.path.join(base, u["fmu"]) for n, u in units.items()}
    wires = []  # (src unit, src var, dst unit, dst var)
    inputs = {}  # system input name -> function
    tables = {t["name"]: table_function(os.path.join(base, t["file"])) for t in spec.get("tables", [])}
    for c in spec.get("connections", []):
        tos = c["to"] if isinstance(c["to"], list) else [c["to"]]
        su, sv = c["from"].split(".", 1)
        for to in tos:
            du, dv = to.split(".", 1)
            wires.append((su, sv, du, dv))
    for b in spec.get("bonds", []):
        sides = []
        for side in (b["a"], b["b"]):
            u, p = side.split(".", 1)
            port = ports_of(fmu_path[u])[p]
            sides.append((u, port))
        sup, rec = sides if sides[0][1]["input"] == "effort" else sides[::-1]
        wires.append((sup[0], sup[1]["flow"], rec[0], rec[1]["flow"]))
        wires.append((rec[0], rec[1]["effort"], sup[0], sup[1]["effort"]))
    conns = {n: {"input": set(), "output": set()} for n in units}
    for su, sv, du, dv in wires:
        if su in units:
            conns[su]["output"].add(sv)
        else:
            inputs[f"{su}_{sv}"] = tables[su][sv]
        conns[du]["input"].add(dv)
    work = tempfile.mkdtemp(prefix="fmpy-ratio-")
    try:
        ns = 'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"'
        x = [f'<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription {ns} version="1.0" name="system">',
             '<ssd:System name="root"><ssd:Connectors>']
        for name in inputs:
            x.append(f'<ssd:Connector name="{name}" kind="input"><ssc:Real/></ssd:Connector>')
        x.append("</ssd:Connectors><ssd:Elements>")
        for n in units:
            x.append(f'<ssd:Component name="{n}" source="resources/{n}.fmu"><ssd:Connectors>')
            for kind in ("input", "output"):
                for v in sorted(conns[n][kind]):
                    x.append(f'<ssd:Connector name="{v}" kind="{kind}"><ssc:Real/></ssd:Connector>')
            x.append("</ssd:Connectors></ssd:Component>")
        x.append("</ssd:Elements><ssd:Connections>")
        for su, sv, du, dv in wires:
            if su in units:
                x.append(f'<ssd:Connection startElement="{su}" startConnector="{sv}" endElement="{du}" endConnector="{dv}"/>')
            else:
                x.append(f'<ssd:Connection startConnector="{su}_{sv}" endElement="{du}" endConnector="{dv}"/>')
        x.append("</ssd:Connections></ssd:System></ssd:SystemStructureDescription>")
        ssp = os.path.join(work, "system.ssp")
        with zipfile.ZipFile(ssp, "w") as z:
            z.writestr("SystemStructure.ssd", "\n".join(x))
            for n in units:
                z.write(fmu_path[n], f"resources/{n}.fmu")
        params = [Parameter(f"{n}.{k}", v) for n, u in units.items() for table in ("parameters", "start") for k, v in u.get(table, {}).items()]
        t0 = time.perf_counter()
        simulate_ssp(ssp, stop_time=stop, step_size=step, parameter_set=ParameterSet(params), input=inputs)
        fmpy_wall = time.perf_counter() - t0
        out = os.path.join(work, "out")
        t0 = time.perf_counter()
        subprocess.run([a.proper, "run", a.system, "--out", out, "--algorithm", "jacobi", "--stop-time", repr(stop), "--step", repr(step), "-q"], check=True)
        proper_wall = time.perf_counter() - t0
        with open(os.path.join(out, "summary.json")) as f:
            run_wall = json.load(f)["wall_time_s"]
        print(f"{a.system}: {round(stop / step)} steps of {step} s, {len(units)} units")
        print(f"fmpy simulate_ssp {fmpy_wall:.2f} s; proper run {proper_wall:.2f} s (process), {run_wall:.2f} s (run)")
        print(f"ratio fmpy/proper = {fmpy_wall / proper_wall:.1f} (process), {fmpy_wall / run_wall:.1f} (run)")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
