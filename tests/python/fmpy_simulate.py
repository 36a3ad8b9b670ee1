"""Simulates an FMU with fmpy at a fixed step and prints the result as CSV.

usage: fmpy_simulate.py FMU STOP STEP 'name=value,...' var1,var2,...
Records at every communication point (output_interval = step), so the rows match a
host stepping t = n * step.
"""
import sys

from fmpy import simulate_fmu

fmu, stop, step, starts, names = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4], sys.argv[5]
start_values = {}
for pair in filter(None, starts.split(",")):
    key, value = pair.split("=")
    start_values[key] = float(value)
result = simulate_fmu(
    fmu,
    stop_time=stop,
    step_size=step,
    output_interval=step,
    start_values=start_values,
    output=names.split(","),
)
columns = ["time"] + names.split(",")
print(",".join(columns))
# fmpy orders the recorded columns by the model's variables, not by the request.
for row in result:
    print(",".join(repr(float(row[c])) for c in columns))
