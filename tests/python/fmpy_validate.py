"""Validates FMUs with fmpy (XSD and the FMI 2.0 rules fmpy checks); prints the number of
problems per FMU as `path: N` and each problem indented. Exit code 0 even with problems:
the Rust test asserts the counts."""
import sys

from fmpy.validation import validate_fmu

for path in sys.argv[1:]:
    problems = validate_fmu(path)
    print(f"{path}: {len(problems)}")
    for p in problems:
        print(f"    {p}")
