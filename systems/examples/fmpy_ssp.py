"""Runs an SSP under fmpy's SSP runner with the package's own parameter sets applied.

    python systems/examples/fmpy_ssp.py SYSTEM.ssp [--stop-time 100] [--step 1e-3] [--print VAR ...]

fmpy's `simulate_ssp` (fmpy 0.3.32) reads the parameter bindings of the package
(`.ssv` files and inline values) but never applies them: it sets only the
`parameter_set` it is given. A package `proper export-ssp` writes keeps each unit's
parameter and start values in `resources/<unit>.ssv`, so without them fmpy runs those
units at their FMUs' defaults. `ssp_parameters` gathers every component's bindings into
one parameter set as `simulate_ssp` expects it (`Component.variable`); `--print` shows
the final value and the extremes of each named connector.
"""
import argparse
import sys

from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd


def ssp_parameters(ssp):
    """The parameter and start values bound to the components of `ssp`, named
    `Component.variable`, later bindings over earlier ones (SSP 1.0 section 5.3.5)."""
    system = read_ssd(ssp).system
    values = {}

    def bind(bindings, scope):
        for binding in bindings:
            for parameter_set in binding.parameterValues:
                for p in parameter_set.parameters:
                    value = p.value
                    if p.type == "Boolean":
                        # fmpy sets a Boolean to `value != 0.0`: the literal "false" would be true.
                        value = 1.0 if value.strip() in ("true", "1") else 0.0
                    values[scope + (binding.prefix or "") + p.name] = value

    for component in find_components(system):
        bind(component.parameterBindings, component.name + ".")
    # The system's bindings name `Component.variable` and override the components'.
    bind(system.parameterBindings, "")
    return ParameterSet(parameters=[Parameter(name=n, value=v) for n, v in values.items()])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("ssp")
    ap.add_argument("--stop-time", type=float, default=1.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--print", nargs="*", default=[], metavar="VAR")
    a = ap.parse_args()
    parameters = ssp_parameters(a.ssp)
    rows = simulate_ssp(a.ssp, stop_time=a.stop_time, step_size=a.step, parameter_set=parameters)
    print(f"{len(rows)} steps to {a.stop_time} s, {len(parameters.parameters)} parameter values applied")
    for name in a.print:
        column = rows[name]
        print(f"{name}: final {float(column[-1]):.6g}, min {float(column.min()):.6g}, max {float(column.max()):.6g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
