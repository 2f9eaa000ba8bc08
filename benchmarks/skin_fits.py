"""What one Hunt-Crossley law can and cannot say about real skin: the seven indentations of
``data/skin`` (an Aurora Scientific lever, 100 to 1000 mN force pulses), fitted one by one and all
seven as one record.

Each trial's depth is measured from its own surface, the lever's resting length in the 0.1 s
before the force ramp begins (at 0.9 s, by the files' protocol: 0.2 s wait, 0.5 s length ramp,
0.2 s wait). Prints:

- per trial: the samples in contact, K, B, n with their 95 % intervals (``huntcrossley fit``'s
  batch fit), B/K, and the effects the adequacy checks name (``docs/fitting.md``);
- the seven as one record (each its own segment in time): the fit and every finding with its
  evidence.

Usage: ``python benchmarks/skin_fits.py``; a few seconds.
"""

import argparse
import textwrap
from pathlib import Path

import numpy as np

from huntcrossley.fit import fit_record
from huntcrossley.io import concatenate, load

SKIN = Path(__file__).resolve().parents[1] / "data" / "skin"
FORCES = (100, 250, 400, 600, 800, 900, 1000)
#: the window before the force ramp whose median length is the surface (s)
REST = (0.8, 0.9)


def trial(force):
    """The trial of target ``force`` (mN), its depth from its resting length, and that length (m)."""
    path = SKIN / f"skin_{force}mN.ddf"
    raw = load(path)
    rest = float(np.median(raw.d[(raw.t >= REST[0]) & (raw.t < REST[1])]))
    return load(path, contact_offset=rest), rest


def _pm(result, name):
    """``value +- 95 % half-width``."""
    value, ci = getattr(result, name), result.ci95[name]
    if value is None:
        return "not identified"
    return f"{value:.3g} +- {0.5 * (ci[1] - ci[0]):.2g}" if ci is not None else f"{value:.3g}"


def main(argv=None):
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    records, findings = [], []
    print("Each trial alone (depth from its resting length; 95 % half-widths):")
    print(f"  {'pulse':>7s} {'rest (mm)':>9s} {'samples':>7s} {'n':>15s} {'K (N/m^n)':>18s} "
          f"{'B (N s/m^(n+1))':>18s} {'B/K (s/m)':>9s}")
    for force in FORCES:
        record, rest = trial(force)
        records.append(record)
        r = fit_record(record)
        ratio = f"{r.B / r.K:.3g}" if r.B is not None and r.K else "-"
        print(f"  {force:4d} mN {rest * 1e3:9.3f} {r.samples_used:7d} {_pm(r, 'n'):>15s} "
              f"{_pm(r, 'K'):>18s} {_pm(r, 'B'):>18s} {ratio:>9s}")
        findings.append(f"{force} mN: {', '.join(f['effect'] for f in r.adequacy) or 'none'}")
    print("  the effects named, per trial:")
    for line in findings:
        print(textwrap.fill(line, 98, initial_indent="    ", subsequent_indent="      "))
    whole = fit_record(concatenate(records))
    print()
    print(f"The seven as one record: {whole.samples_used} samples in contact, n = {_pm(whole, 'n')}, "
          f"R^2 = {whole.r2:.3f}")
    for finding in whole.adequacy:
        print(textwrap.fill(f"{finding['effect']}: {finding['evidence']}", 98, initial_indent="  ",
                            subsequent_indent="    "))


if __name__ == "__main__":
    main()
