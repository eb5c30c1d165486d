"""Fig. 2(a) of Modi & Misra (1979): combination deployment 1 km -> ~100 km, no drag.

Equivalent to `jaxtether reproduce fig2a --out DIR`; kept as a script so the case can be
edited and re-run. Usage: `python experiments/fig2a.py [--out DIR] [--num-modes N]`.
"""

import argparse

from jaxtether.cli import main

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out", help="output directory (default: out)")
    parser.add_argument("--num-modes", default="4", help="modes per plane (default 4)")
    arguments = parser.parse_args()
    raise SystemExit(
        main(["reproduce", "fig2a", "--out", arguments.out, "--num-modes", arguments.num_modes])
    )
