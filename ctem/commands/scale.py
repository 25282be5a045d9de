"""``ctem scale``: one impactor to its crater, or a crater back to its impactor.

Forward: ``--impactor-diameter M --velocity M_S``; inverse: ``--crater-diameter M
--velocity M_S``. The target is a preset (``--target``, see ``ctem targets``) or
explicit ``--gravity --target-density --k1 --mu --strength``. Scaling follows
Minton, Richardson & Fassett (2015) Eqs. 6-14 (see :mod:`ctem.scaling`).
"""

from __future__ import annotations

import json

EXPLICIT = (("gravity", "gravity_m_s2"), ("target_density", "density_kg_m3"), ("k1", "k1"),
            ("mu", "mu"), ("strength", "strength_pa"))


def register(subparsers):
    """Add the ``scale`` subcommand."""
    p = subparsers.add_parser("scale", help="impactor to crater diameter, or the inverse",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("--impactor-diameter", type=float, metavar="M", help="impactor diameter [m]")
    p.add_argument("--crater-diameter", type=float, metavar="M",
                   help="final crater diameter [m] (inverse: find the impactor)")
    p.add_argument("--velocity", type=float, required=True, metavar="M_S", help="impact speed [m/s]")
    p.add_argument("--angle", type=float, default=90.0, metavar="DEG",
                   help="impact angle from the horizontal [deg] (default 90, vertical, as the "
                        "original CTEM test craters: TESTANG = 90)")
    p.add_argument("--target", metavar="PRESET",
                   help="material preset (default lunar-hard-rock; see `ctem targets`)")
    p.add_argument("--gravity", type=float, metavar="M_S2", help="surface gravity [m/s^2]")
    p.add_argument("--target-density", type=float, metavar="KG_M3", help="target density [kg/m^3]")
    p.add_argument("--k1", type=float, help="Holsapple volume-scaling coefficient K1")
    p.add_argument("--mu", type=float, help="Holsapple velocity exponent mu")
    p.add_argument("--strength", type=float, metavar="PA", help="effective strength Ybar [Pa]")
    p.add_argument("--impactor-density", type=float, default=2500.0, metavar="KG_M3",
                   help="impactor density [kg/m^3] (default 2500)")
    p.add_argument("--thermal-profile", choices=("TP1", "TP2"),
                   help="basin thermal profile (Potter et al. 2012); needed for basins")
    p.add_argument("--basin-impactor-diameter", type=float, default=35e3, metavar="M",
                   help="impactor diameter above which basin scaling applies [m] (default 35000)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)
    return p


def resolve_target(args):
    """The :class:`ctem.scaling.Target` named by the target options."""
    from ctem import scaling
    from ctem.errors import UserError

    given = [opt for opt, _ in EXPLICIT if getattr(args, opt) is not None]
    if args.target is not None and given:
        raise UserError("--target: give a preset or explicit --gravity --target-density --k1 --mu "
                        "--strength, not both")
    if not given:
        return scaling.get_target(args.target or "lunar-hard-rock")
    missing = ["--" + opt.replace("_", "-") for opt, _ in EXPLICIT if getattr(args, opt) is None]
    if missing:
        raise UserError(f"{missing[0]}: required with explicit target options (missing {' '.join(missing)})")
    return scaling.Target(name="custom", source="command line",
                          **{field: float(getattr(args, opt)) for opt, field in EXPLICIT})


def run(args) -> int:
    """Scale and print a table, or JSON with ``--json``."""
    from ctem import scaling
    from ctem.errors import UserError

    if (args.impactor_diameter is None) == (args.crater_diameter is None):
        raise UserError("--impactor-diameter/--crater-diameter: give exactly one of the two")
    _check_option("--velocity", args.velocity)
    _check_option("--impactor-density", args.impactor_density)
    _check_option("--basin-impactor-diameter", args.basin_impactor_diameter)
    if not 0 < args.angle <= 90:
        raise UserError(f"--angle: must be in (0, 90] (got {args.angle})")
    target = resolve_target(args)
    common = dict(impactor_density_kg_m3=args.impactor_density,
                  basin_impactor_diameter_m=args.basin_impactor_diameter,
                  thermal_profile=args.thermal_profile)
    if args.crater_diameter is not None:
        if not args.crater_diameter > 0:
            raise UserError(f"--crater-diameter: must be > 0 (got {args.crater_diameter})")
        impactor_m = float(scaling.impactor_diameter_for_crater_m(
            args.crater_diameter, args.velocity, args.angle, target, **common))
    else:
        if not args.impactor_diameter > 0:
            raise UserError(f"--impactor-diameter: must be > 0 (got {args.impactor_diameter})")
        impactor_m = args.impactor_diameter
    basin = impactor_m > args.basin_impactor_diameter
    if basin and args.thermal_profile is None:
        raise UserError("--thermal-profile: required for basin impactors (TP1 or TP2)")
    res = scaling.scale_impactors(impactor_m, args.velocity, args.angle, target, **common)
    out = {
        "impactor_diameter_m": impactor_m,
        "velocity_m_s": args.velocity,
        "angle_deg": args.angle,
        "impactor_density_kg_m3": args.impactor_density,
        "target": target.to_dict(),
        "transient_diameter_m": float(res["transient_diameter_m"]),
        "simple_diameter_m": float(res["simple_diameter_m"]),
        "final_diameter_m": float(res["final_diameter_m"]),
        "regime": scaling.REGIME_NAMES[int(res["regime"])],
        "transition_diameter_m": float(res["transition_diameter_m"]),
        "gravity_transient_radius_m": float(res["gravity_transient_radius_m"]),
        "transient_radius_m": float(res["transient_radius_m"]),
        "pike_floor_depth_m": float(scaling.pike_floor_depth_m(res["final_diameter_m"])),
        "thermal_profile": args.thermal_profile if basin else None,
    }
    if args.crater_diameter is not None:
        out["crater_diameter_m"] = args.crater_diameter
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    rows = [(k, v) for k, v in out.items() if k != "target"]
    rows.insert(4, ("target", f"{target.name} (g {target.gravity_m_s2:g} m/s^2, rho {target.density_kg_m3:g} "
                              f"kg/m^3, K1 {target.k1:g}, mu {target.mu:g}, Ybar {target.strength_pa:g} Pa)"))
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {text}")
    return 0


def _check_option(option, value):
    from ctem.errors import UserError

    if not (value > 0 and value != float("inf")):
        raise UserError(f"{option}: must be > 0 (got {value})")
