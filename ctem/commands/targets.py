"""``ctem targets``: the material presets with every parameter and its source.

The presets are :data:`ctem.scaling.TARGETS` (Holsapple 1993 constants as tabulated by
Richardson 2009, plus the paper's lunar hard rock and the original CTEM example target).
"""

from __future__ import annotations

import json


def register(subparsers):
    """Add the ``targets`` subcommand."""
    p = subparsers.add_parser("targets", help="list the target material presets",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Print every preset: name, g, density, K1, mu, Ybar and source."""
    from ctem.scaling import TARGETS

    if args.json:
        print(json.dumps({name: t.to_dict() for name, t in TARGETS.items()}, indent=2))
        return 0
    header = ("name", "gravity_m_s2", "density_kg_m3", "k1", "mu", "strength_pa", "source")
    rows = [header] + [(t.name, f"{t.gravity_m_s2:g}", f"{t.density_kg_m3:g}", f"{t.k1:g}",
                        f"{t.mu:g}", f"{t.strength_pa:g}", t.source) for t in TARGETS.values()]
    widths = [max(len(r[i]) for r in rows) for i in range(len(header) - 1)]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r[:-1], widths)) + "  " + r[-1])
    return 0
