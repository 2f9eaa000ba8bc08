"""docs/fitting.md's viscoelastic example, as a terminal shows it.

Writes the standard linear solid record of ``python tests/adequacy_records.py ve 1
viscoelastic.csv`` into a temporary folder and runs ``huntcrossley fit viscoelastic.csv
--contact-offset 0`` there, printing its warnings (standard error) and its report (standard
output) in the order they come. Usage: ``python benchmarks/viscoelastic_fit.py``; a few seconds.
"""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main():
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, str(ROOT / "tests" / "adequacy_records.py"), "ve", "1",
                        "viscoelastic.csv"], cwd=tmp, check=True)
        proc = subprocess.run([sys.executable, "-m", "huntcrossley.cli", "fit", "viscoelastic.csv",
                               "--contact-offset", "0"], cwd=tmp, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True,
                              env=dict(os.environ, PYTHONUNBUFFERED="1"))
    # the one-time notice that the kernels are compiling is not the command's output
    sys.stdout.writelines(line for line in proc.stdout.splitlines(keepends=True)
                          if not line.startswith("huntcrossley: compiling the kernels"))
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
