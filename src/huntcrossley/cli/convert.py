"""``huntcrossley convert``: restitution to damping and back, Hertz and flat-punch constants to K, B,
n, a fitted K to an equivalent modulus, and the table of what each restitution relation delivers."""

from __future__ import annotations

import argparse
import math

from huntcrossley._validate import InputError
from huntcrossley.cli.common import _number, emit_json, nonnegative, positive

#: convert: each conversion -> (the options it needs, the options it may take)
CONVERSIONS = {
    "restitution": (("K", "n", "impact_speed"), ("restitution", "B", "relation")),
    "hertz": (("youngs_modulus", "poisson_ratio", "radius"),
              ("other_youngs_modulus", "other_poisson_ratio", "other_radius", "geometry", "restitution",
               "impact_speed")),
    "modulus": (("K", "n", "radius"), ("geometry", "depth", "poisson_ratio")),
    "restitution-table": ((), ("targets",)),
}


#: every option of convert, for refusing one that a conversion does not take
CONVERT_OPTIONS = ("K", "B", "n", "restitution", "impact_speed", "relation", "youngs_modulus",
                   "poisson_ratio", "radius", "other_youngs_modulus", "other_poisson_ratio",
                   "other_radius", "geometry", "depth", "targets")



def _restitution(text):
    """argparse type: a coefficient of restitution, in (0, 1]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"a restitution must be in (0, 1], got {text}")
    return v



def _targets(text):
    """argparse type: comma-separated restitutions in (0, 1]."""
    return tuple(_restitution(part.strip()) for part in text.split(","))



def _fixed(value, places):
    """``value`` with ``places`` decimals where they show two significant digits or more and it is
    below 1e6, else with ``places`` significant figures: a restitution of 1e-300 is not 0.000, an
    ``a`` of 1e300 not three hundred digits."""
    if value == 0 or 10.0 ** (1 - places) <= abs(value) < 1e6:
        return f"{value:.{places}f}"
    return f"{value:.{places}g}"


def _relation_rows(K, e, v0):
    """What each relation gives for restitution ``e``: its ``a``, its B (None, with the reason, where
    that is beyond the float range) and the restitution it delivers."""
    from huntcrossley.model import restitution as rs

    rows = {}
    for r in rs.RELATIONS:
        row = rows[r] = {"a": rs.damping_factor(e, r), "B": None, "delivers": rs.delivered_restitution(e, r)}
        try:
            row["B"] = rs.damping(K, e, v0, r)
        except InputError as error:
            row["B_error"] = str(error)
    return rows


def _convert_options(args):
    """The values of the options ``args.conversion`` takes, refusing the missing and the foreign."""
    needs, takes = CONVERSIONS[args.conversion]
    flag = "--{}".format
    missing = [flag(k.replace("_", "-")) for k in needs if getattr(args, k) is None]
    if missing:
        raise InputError(f"convert {args.conversion} needs {', '.join(missing)}")
    foreign = [flag(k.replace("_", "-")) for k in sorted(set(CONVERT_OPTIONS) - set(needs) - set(takes))
               if getattr(args, k) is not None]
    if foreign:
        raise InputError(f"{', '.join(foreign)} does not apply to convert {args.conversion}")
    return {k: getattr(args, k) for k in needs + takes if getattr(args, k) is not None}


def cmd_convert(args):
    from huntcrossley.model import hertz
    from huntcrossley.model import restitution as rs
    from huntcrossley.model.contact import HuntCrossley

    given = _convert_options(args)
    if args.conversion == "restitution":
        K, n, v0 = given["K"], given["n"], given["impact_speed"]
        if ("restitution" in given) == ("B" in given):
            raise InputError("convert restitution needs --restitution (gives B) or --B (gives the "
                             "restitution), one of them")
        if "B" in given:
            if "relation" in given:
                raise InputError("--relation applies with --restitution (the restitution of a B is exact)")
            a = rs.damping_ratio(K, given["B"], v0)  # refused beyond the float range
            e = rs.exact_restitution(a)
            result = {"K": K, "B": given["B"], "n": n, "impact_speed": v0, "a": a, "restitution": e}
            if args.json:
                emit_json(result)
                return 0
            print(f"K = {K:g} N/m^{n:g}, B = {given['B']:g} N s/m^{n + 1:g} met at {v0:g} m/s: "
                  f"restitution {_fixed(e, 6)} (exact, any mass; a = B v0 / K = {a:.6g})")
            return 0
        e, relation = given["restitution"], given.get("relation", "exact")
        B = rs.damping(K, e, v0, relation)  # refused beyond the float range, as in the API
        rows = _relation_rows(K, e, v0)
        result = {"K": K, "n": n, "restitution": e, "impact_speed": v0, "relation": relation, "B": B,
                  "a": rows[relation]["a"], "delivers": rows[relation]["delivers"], "relations": rows}
        if args.json:
            emit_json(result)
            return 0
        print(f"K = {K:g} N/m^{n:g}, restitution {e:g} at {v0:g} m/s by the {relation} relation: "
              f"B = {B:.6g} N s/m^{n + 1:g} (a = B v0 / K = {result['a']:.6g})")
        print(f"  {'relation':<20} {'a = B v0 / K':>13} {'B':>13}  delivers e")
        for r, row in rows.items():
            shown = "out of range" if row["B"] is None else f"{row['B']:.6g}"
            print(f"  {r:<20} {row['a']:>13.6g} {shown:>13}  {_fixed(row['delivers'], 6)}")
        return 0
    if args.conversion == "hertz":
        geometry = given.get("geometry", "sphere")
        common = {k: given[k] for k in ("other_youngs_modulus", "other_poisson_ratio", "restitution",
                                        "impact_speed") if k in given}
        E_star = hertz.contact_modulus(given["youngs_modulus"], given["poisson_ratio"],
                                       common.get("other_youngs_modulus", math.inf),
                                       common.get("other_poisson_ratio", 0.0))
        if geometry == "sphere":
            m = HuntCrossley.from_hertz(given["youngs_modulus"], given["poisson_ratio"], given["radius"],
                                 other_radius=given.get("other_radius", math.inf), **common)
            radius = hertz.effective_radius(given["radius"], given.get("other_radius", math.inf))
        else:
            if "other_radius" in given:
                raise InputError("--other-radius applies to a sphere; a flat punch has one radius")
            m = HuntCrossley.from_flat_punch(given["youngs_modulus"], given["poisson_ratio"], given["radius"],
                                      **common)
            radius = given["radius"]
        result = {"geometry": geometry, "K": m.K, "B": m.B, "n": m.n, "contact_modulus": E_star,
                  "radius": radius, "restitution": given.get("restitution"),
                  "impact_speed": given.get("impact_speed")}
        if args.json:
            emit_json(result)
            return 0
        where = "R*" if geometry == "sphere" else "a"
        print(f"{geometry}: E* = {E_star:.6g} Pa, {where} = {radius:.6g} m")
        print(f"  K = {m.K:.6g} N/m^{m.n:g}, B = {m.B:.6g} N s/m^{m.n + 1:g}, n = {m.n:g}"
              + (f"  (restitution {given['restitution']:g} at {given['impact_speed']:g} m/s, exact)"
                 if "restitution" in given else ""))
        return 0
    if args.conversion == "modulus":
        geometry = given.get("geometry", "sphere")
        E_star = hertz.equivalent_modulus(given["K"], given["n"], geometry=geometry, radius=given["radius"],
                                          depth=given.get("depth"))
        result = {"geometry": geometry, "K": given["K"], "n": given["n"], "radius": given["radius"],
                  "depth": given.get("depth"), "contact_modulus": E_star, "youngs_modulus": None,
                  "poisson_ratio": given.get("poisson_ratio")}
        if "poisson_ratio" in given:
            result["youngs_modulus"] = hertz.equivalent_modulus(
                given["K"], given["n"], geometry=geometry, radius=given["radius"], depth=given.get("depth"),
                poisson_ratio=given["poisson_ratio"])
        if args.json:
            emit_json(result)
            return 0
        at = f" (secant, at {given['depth']:g} m)" if given.get("depth") is not None else ""
        print(f"K = {given['K']:g} N/m^{given['n']:g} as a {geometry} of radius {given['radius']:g} m: "
              f"E* = {E_star:.6g} Pa{at}")
        if result["youngs_modulus"] is not None:
            print(f"  Young's modulus against a rigid indenter, nu = {given['poisson_ratio']:g}: "
                  f"E = {result['youngs_modulus']:.6g} Pa")
        return 0
    targets = given.get("targets", (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99))
    table = rs.restitution_table(targets)
    if args.json:
        emit_json({"relations": list(rs.RELATIONS),
                   "rows": [{"target": e, **{r: {"a": a, "delivers": got} for r, (a, got) in row.items()}}
                            for e, row in table]})
        return 0
    names = [r for r in rs.RELATIONS if r != "exact"]
    print("target e | exact a | " + " | ".join(f"{r}: a, delivers e" for r in names))
    print("|".join(["---"] * (2 + len(names))))
    for e, row in table:
        print(f"{e:g} | {_fixed(row['exact'][0], 4)} | "
              + " | ".join(f"{_fixed(row[r][0], 4)}, {_fixed(row[r][1], 3)}" for r in names))
    return 0


def _convert_arguments(p):
    from huntcrossley.model.hertz import GEOMETRIES
    from huntcrossley.model.restitution import RELATIONS

    modulus = _number("positive")  # inf is refused; a rigid other body is the default

    p.add_argument("conversion", choices=tuple(CONVERSIONS),
                   help="restitution: B from a restitution (or the restitution of a B); hertz: K, B, n "
                        "from elastic constants; modulus: the equivalent modulus of a K; "
                        "restitution-table: what each relation delivers")
    p.add_argument("--K", type=positive, default=None, help="stiffness, N/m^n")
    p.add_argument("--B", type=nonnegative, default=None, help="damping, N s/m^(n+1)")
    p.add_argument("--n", type=positive, default=None, help="exponent")
    p.add_argument("--restitution", type=_restitution, default=None,
                   help="coefficient of restitution, in (0, 1]")
    p.add_argument("--impact-speed", type=positive, default=None, help="impact speed, m/s")
    p.add_argument("--relation", choices=RELATIONS, default=None,
                   help="restitution to damping relation (default exact)")
    p.add_argument("--youngs-modulus", type=modulus, default=None, help="Young's modulus, Pa")
    p.add_argument("--poisson-ratio", type=_number("finite"), default=None, help="Poisson ratio")
    p.add_argument("--radius", type=positive, default=None,
                   help="m: the sphere's (hertz), R* or the punch's (modulus)")
    p.add_argument("--other-youngs-modulus", type=modulus, default=None,
                   help="the other body's Young's modulus, Pa (default: rigid)")
    p.add_argument("--other-poisson-ratio", type=_number("finite"), default=None,
                   help="the other body's Poisson ratio (default 0)")
    p.add_argument("--other-radius", type=positive, default=None,
                   help="the other sphere's radius, m (default: a plane)")
    p.add_argument("--geometry", choices=tuple(GEOMETRIES), default=None, help="default sphere")
    p.add_argument("--depth", type=positive, default=None,
                   help="modulus: reference depth, m, when n is not the geometry's")
    p.add_argument("--targets", type=_targets, default=None,
                   help="restitution-table: comma-separated targets (default 0.1 to 0.99)")
    p.add_argument("--json", action="store_true", help="JSON on stdout")
    p.set_defaults(func=cmd_convert)
