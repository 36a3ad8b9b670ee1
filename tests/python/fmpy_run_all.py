"""Runs every FMU given standalone in fmpy for STOP seconds at its DefaultExperiment step
(default inputs) and prints `path: rows finite` per FMU; exits non-zero on any failure."""
import sys

import numpy as np
from fmpy import read_model_description, simulate_fmu

stop = float(sys.argv[1])
for path in sys.argv[2:]:
    md = read_model_description(path)
    step = float(md.defaultExperiment.stepSize) if md.defaultExperiment and md.defaultExperiment.stepSize else 1e-3
    result = simulate_fmu(path, stop_time=stop, step_size=step, output_interval=step)
    finite = all(np.all(np.isfinite(result[name])) for name in result.dtype.names)
    print(f"{path}: {len(result)} {finite}")
