"""Record a sphere pressed into a half space by OpenSim and by Drake: the test data in data/engines/.

Each engine gets a minimal model, a rigid sphere on a vertical slider above a half space fixed to
ground, with the contact parameters set per surface the way a user sets them on that engine. The
sphere's height is prescribed (a kinematic driver): at every sample the slider's position and speed
are set on the engine's state from a two-tone depth profile, and the normal force is read from the
engine's own contact output at that state:

- OpenSim: ``HuntCrossleyForce.getRecordValues`` (the force the element applies to the sphere's
  body), the element being Simbody's ``SimTK::HuntCrossleyForce`` underneath;
- Drake: a continuous-time ``MultibodyPlant`` (``time_step = 0``) with point contact only; its
  ``ContactResults`` output (the point pair's force and penetration depth).

Nothing is integrated, so each sample is the engine's contact law at exactly the recorded depth and
rate. Every record is checked against the law as read from the engine's source (``simbody_force``,
``drake_force`` below; ``data/engines/README.md`` cites the files): the script stops with an error if
any sample differs by more than 1e-9 relative.

Writes ``<name>.csv`` (``time (s),depth (m),depth rate (m/s),force (N)``, readable by
``huntcrossley fit``) and ``<name>.json`` (engine and version, every parameter as set on the engine,
the motion, the Hunt-Crossley K, B, n the law implies, the agreement) for each engine.

Usage, in an environment with the engines (``pip install opensim drake numpy``)::

    python tools/make_engine_records.py                       # both, into data/engines/
    python tools/make_engine_records.py --engine drake --out DIR
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import platform
import sys
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np

SAMPLE_RATE = 1000.0  # Hz
DURATION = 3.0  # s; samples at k / SAMPLE_RATE, k = 0 .. 3000
TOLERANCE = 1e-9  # largest relative difference allowed between the engine and the law

# OpenSim: a 5 cm sphere, Hertz contact, depths 1-3 mm, tones at 4 and 17 Hz. The two surfaces get
# different values so that the records exercise the engine's combination rule.
OPENSIM_CASE = {
    "radius": 0.05,  # m
    "surfaces": {  # as set on HuntCrossleyForce::ContactParameters, one per geometry
        "sphere": {"stiffness": 2.0e6, "dissipation": 3.0, "static_friction": 0.0,
                   "dynamic_friction": 0.0, "viscous_friction": 0.0},
        "plane": {"stiffness": 1.0e7, "dissipation": 1.0, "static_friction": 0.0,
                  "dynamic_friction": 0.0, "viscous_friction": 0.0},
    },
    "transition_velocity": 0.01,  # m/s, OpenSim's default (friction only; no slip here)
    "motion": {"kind": "two-tone", "mean": 2.0e-3,
               "tones": [{"amplitude": 0.6e-3, "frequency": 4.0, "phase": 0.0},
                         {"amplitude": 0.4e-3, "frequency": 17.0, "phase": 0.0}]},
}

# Drake: point contact (n = 1), depths 0.1-1 mm, the same tones.
DRAKE_CASE = {
    "radius": 0.05,  # m
    "surfaces": {  # as set with AddContactMaterial on each geometry's ProximityProperties
        "sphere": {"point_stiffness": 2.0e4, "hunt_crossley_dissipation": 6.0,
                   "static_friction": 0.0, "dynamic_friction": 0.0},
        "plane": {"point_stiffness": 5.0e4, "hunt_crossley_dissipation": 2.0,
                  "static_friction": 0.0, "dynamic_friction": 0.0},
    },
    "motion": {"kind": "two-tone", "mean": 0.55e-3,
               "tones": [{"amplitude": 0.27e-3, "frequency": 4.0, "phase": 0.0},
                         {"amplitude": 0.18e-3, "frequency": 17.0, "phase": 0.0}]},
}

COLUMNS = ["time (s)", "depth (m)", "depth rate (m/s)", "force (N)"]


# --------------------------------------------------------------------------------------------
# The motion and the engines' laws (pure numpy)
# --------------------------------------------------------------------------------------------

def sample_times():
    n = int(round(DURATION * SAMPLE_RATE))
    return np.arange(n + 1) / SAMPLE_RATE


def depth_profile(t, motion):
    """Depth ``mean + sum a sin(2 pi f t + phase)`` (m) and its rate (m/s)."""
    t = np.asarray(t, dtype=float)
    d = np.full_like(t, motion["mean"])
    dd = np.zeros_like(t)
    for tone in motion["tones"]:
        w = 2.0 * math.pi * tone["frequency"]
        d += tone["amplitude"] * np.sin(w * t + tone["phase"])
        dd += tone["amplitude"] * w * np.cos(w * t + tone["phase"])
    return d, dd


def simbody_combined(E1, c1, E2, c2):
    """Simbody's pair combination (HuntCrossleyForceImpl.h, HuntCrossleyForce.cpp): each surface's
    stiffness is stored as ``E^(2/3)``; ``s1 = p2 / (p1 + p2)``, ``p = p1 s1``, ``c = c1 s1 + c2 s2``.
    Returns ``(E_eff, c)`` with ``E_eff = p^(3/2)``."""
    p1, p2 = E1 ** (2.0 / 3.0), E2 ** (2.0 / 3.0)
    s1 = p2 / (p1 + p2)
    p = p1 * s1
    return p ** 1.5, c1 * s1 + c2 * (1.0 - s1)


def simbody_hc(radius, E1, c1, E2, c2):
    """(K, B, n) of ``F = (4/3) sqrt(R) E_eff x^1.5 (1 + 1.5 c xdot)``."""
    E, c = simbody_combined(E1, c1, E2, c2)
    K = 4.0 / 3.0 * math.sqrt(radius) * E
    return K, 1.5 * c * K, 1.5


def simbody_force(x, xdot, radius, E1, c1, E2, c2):
    """SimTK::HuntCrossleyForceImpl::calcForce, normal part, in the source's own order of operations;
    zero where ``x <= 0`` (no contact) or where the law is <= 0 (the element applies nothing)."""
    x = np.asarray(x, dtype=float)
    xdot = np.asarray(xdot, dtype=float)
    p1, p2 = E1 ** (2.0 / 3.0), E2 ** (2.0 / 3.0)
    s1 = p2 / (p1 + p2)
    s2 = 1.0 - s1
    k = p1 * s1
    c = c1 * s1 + c2 * s2
    xp = np.where(x > 0, x, 0.0)
    fH = 4.0 / 3.0 * k * xp * np.sqrt(radius * k * xp)
    f = fH * (1.0 + 1.5 * c * xdot)
    return np.where((x > 0) & (f > 0), f, 0.0)


def drake_combined(k1, d1, k2, d2):
    """Drake's CombinePointContactParameters: ``k = k1 k2 / (k1 + k2)``,
    ``d = k2 / (k1 + k2) d1 + k1 / (k1 + k2) d2`` (0 where k1 + k2 = 0)."""
    s = k1 + k2
    if s == 0.0:
        return 0.0, 0.0
    return k1 * k2 / s, k2 / s * d1 + k1 / s * d2


def drake_hc(k1, d1, k2, d2):
    """(K, B, n) of ``f = k x (1 + d xdot)``."""
    k, d = drake_combined(k1, d1, k2, d2)
    return k, k * d, 1.0


def drake_force(x, xdot, k1, d1, k2, d2):
    """MultibodyPlant::CalcContactResultsPointPairContinuous, normal part: ``k x (1 + d xdot)`` where
    positive, else no contact pair is reported (zero force)."""
    x = np.asarray(x, dtype=float)
    xdot = np.asarray(xdot, dtype=float)
    k, d = drake_combined(k1, d1, k2, d2)
    f = k * x * (1.0 + d * xdot)
    return np.where((x > 0) & (f > 0), f, 0.0)


def _agreement(force, law):
    err = np.abs(force - law)
    rel = err / np.maximum(np.abs(law), np.finfo(float).tiny)
    return {"max_abs_error": float(err.max()), "max_rel_error": float(rel.max()),
            "rms_rel_error": float(np.sqrt(np.mean(rel**2)))}


def _ranges(d, dd, f):
    return {"depth": [float(d.min()), float(d.max())], "depth_rate": [float(dd.min()), float(dd.max())],
            "force": [float(f.min()), float(f.max())]}


# --------------------------------------------------------------------------------------------
# OpenSim
# --------------------------------------------------------------------------------------------

def _opensim_model(case):
    """Load a model with one HuntCrossleyForce::ContactParameters per geometry. The Python bindings
    do not wrap ContactParameters, so the model is built with the API (one parameter set), written
    as an .osim file, given a second parameter set there and read back: the way per-surface values
    are set in an OpenSim model file."""
    import opensim as osim

    osim.Logger.setLevelString("warn")  # not the model-loaded notes
    R = case["radius"]
    sph, pln = case["surfaces"]["sphere"], case["surfaces"]["plane"]
    model = osim.Model()
    model.setName("sphere_on_plane")
    model.setGravity(osim.Vec3(0.0, 0.0, 0.0))
    ball = osim.Body("ball", 1.0, osim.Vec3(0.0), osim.Inertia(0.4 * R * R))
    model.addBody(ball)
    # the slider's axis is its frames' x axis, turned onto ground's +y: the coordinate is the
    # height of the sphere's centre above the plane
    turn = osim.Vec3(0.0, 0.0, math.pi / 2)
    joint = osim.SliderJoint("slider", model.getGround(), osim.Vec3(0.0), turn, ball, osim.Vec3(0.0), turn)
    joint.updCoordinate().setName("height")
    model.addJoint(joint)
    # a ContactHalfSpace fills x > 0 of its frame; turned by -90 deg about z it fills y < 0
    plane = osim.ContactHalfSpace(osim.Vec3(0.0), osim.Vec3(0.0, 0.0, -math.pi / 2), model.getGround(),
                                  "plane")
    sphere = osim.ContactSphere(R, osim.Vec3(0.0), ball, "sphere")
    model.addContactGeometry(plane)
    model.addContactGeometry(sphere)
    force = osim.HuntCrossleyForce()
    force.setName("contact")
    force.addGeometry("sphere")
    force.setStiffness(sph["stiffness"])
    force.setDissipation(sph["dissipation"])
    force.setStaticFriction(sph["static_friction"])
    force.setDynamicFriction(sph["dynamic_friction"])
    force.setViscousFriction(sph["viscous_friction"])
    force.setTransitionVelocity(case["transition_velocity"])
    model.addForce(force)
    model.finalizeConnections()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sphere_on_plane.osim"
        model.printToXML(str(path))
        text = path.read_text()
        tag = "HuntCrossleyForce::ContactParameters"
        start, end = text.index(f"<{tag}>"), text.index(f"</{tag}>") + len(f"</{tag}>")
        block = text[start:end]
        second = block
        for name, value in (("geometry", "plane"), ("stiffness", repr(pln["stiffness"])),
                            ("dissipation", repr(pln["dissipation"])),
                            ("static_friction", repr(pln["static_friction"])),
                            ("dynamic_friction", repr(pln["dynamic_friction"])),
                            ("viscous_friction", repr(pln["viscous_friction"]))):
            i, j = second.index(f"<{name}>"), second.index(f"</{name}>")
            second = second[:i] + f"<{name}>{value}" + second[j:]
        path.write_text(text[:end] + "\n" + second + text[end:])
        loaded = osim.Model(str(path))
        # the model as loaded holds one parameter set per geometry, with the values meant for it
        again = Path(tmp) / "again.osim"
        loaded.printToXML(str(again))
        blocks = again.read_text().split(f"<{tag}>")[1:]
        held = {}
        for b in blocks:
            field = {nm: b[b.index(f"<{nm}>") + len(nm) + 2:b.index(f"</{nm}>")].strip()
                     for nm in ("geometry", "stiffness", "dissipation")}
            held[field["geometry"]] = (float(field["stiffness"]), float(field["dissipation"]))
        meant = {g: (s["stiffness"], s["dissipation"]) for g, s in case["surfaces"].items()}
        if held != meant:
            raise SystemExit(f"opensim: the model holds {held}, meant {meant}")
    state = loaded.initSystem()
    hc = osim.HuntCrossleyForce.safeDownCast(loaded.getForceSet().get("contact"))
    return loaded, state, hc


def _opensim_eval(model, state, hc, height, speed):
    """Set the slider, realise, and return (depth the engine sees, its rate, force on the sphere)."""
    import opensim as osim

    coord = model.getCoordinateSet().get("height")
    coord.setValue(state, height, False)
    coord.setSpeedValue(state, speed)
    model.realizeDynamics(state)
    labels = hc.getRecordLabels()
    values = hc.getRecordValues(state)
    names = [labels.get(i) for i in range(labels.size())]
    fy = values.get(names.index("contact.ball.force.Y"))
    q, u = coord.getValue(state), coord.getSpeedValue(state)
    radius = osim.ContactSphere.safeDownCast(model.getContactGeometrySet().get("sphere")).getRadius()
    return radius - q, -u, fy


def record_opensim(case=OPENSIM_CASE):
    import opensim as osim

    R = case["radius"]
    sph, pln = case["surfaces"]["sphere"], case["surfaces"]["plane"]
    law_args = (R, sph["stiffness"], sph["dissipation"], pln["stiffness"], pln["dissipation"])
    model, state, hc = _opensim_model(case)
    t = sample_times()
    d_set, dd_set = depth_profile(t, case["motion"])
    rows = [_opensim_eval(model, state, hc, R - d, -dd) for d, dd in zip(d_set, dd_set, strict=True)]
    d, dd, f = (np.array(c) for c in zip(*rows, strict=True))
    law = simbody_force(d, dd, *law_args)
    K, B, n = simbody_hc(*law_args)
    E_eff, c_eff = simbody_combined(*law_args[1:])

    # spot checks away from the record: no pull on fast withdrawal, nothing out of contact
    spots = []
    for x, v in ((2.0e-3, -1.0), (-1.0e-3, 0.0), (2.0e-3, 0.0)):
        ex, ev, ef = _opensim_eval(model, state, hc, R - x, -v)
        unclipped = float(4.0 / 3.0 * math.sqrt(R) * E_eff * max(ex, 0.0) ** 1.5 * (1 + 1.5 * c_eff * ev))
        spots.append({"depth": ex, "depth_rate": ev, "engine_force": ef, "law_unclipped": unclipped,
                      "law": float(simbody_force(ex, ev, *law_args))})
    # the same sphere with both surfaces at the sphere's values (the common one-parameter-set use)
    same = dict(case, surfaces={"sphere": sph, "plane": dict(sph)})
    m2, s2, hc2 = _opensim_model(same)
    ex, ev, ef = _opensim_eval(m2, s2, hc2, R - 2.0e-3, -0.02)
    same_args = (R, sph["stiffness"], sph["dissipation"], sph["stiffness"], sph["dissipation"])
    spots.append({"surfaces": "both at the sphere's values", "depth": ex, "depth_rate": ev,
                  "engine_force": ef, "law": float(simbody_force(ex, ev, *same_args)),
                  "hc": dict(zip("KBn", simbody_hc(*same_args), strict=True))})

    sidecar = {
        "engine": "OpenSim",
        "engine_version": metadata.version("opensim"),
        "engine_build": osim.GetVersionAndDate(),
        "python": platform.python_version(),
        "force_element": "OpenSim::HuntCrossleyForce (SimTK::HuntCrossleyForce in a "
                         "GeneralContactSubsystem contact set)",
        "geometry": {
            "sphere": {"type": "ContactSphere", "radius": R, "frame": "body 'ball' on a SliderJoint "
                       "whose coordinate 'height' is the centre's height above the plane"},
            "plane": {"type": "ContactHalfSpace", "frame": "ground, orientation (0, 0, -pi/2): fills y < 0"},
        },
        "surfaces": case["surfaces"],
        "surface_parameter_units": {"stiffness": "Pa (a plane-strain modulus E per surface)",
                                    "dissipation": "s/m", "friction": "dimensionless; viscous s/m"},
        "transition_velocity": case["transition_velocity"],
        "law": "F = (4/3) sqrt(R) E_eff x^(3/2) (1 + (3/2) c xdot), F = 0 where this is <= 0; "
               "p_i = E_i^(2/3), s1 = p2/(p1+p2), E_eff = (p1 s1)^(3/2), c = c1 s1 + c2 (1 - s1)",
        "combined": {"E_eff": E_eff, "dissipation": c_eff, "effective_radius": R},
        "hc": {"K": K, "B": B, "n": n},
        "hc_units": {"K": "N/m^1.5", "B": "N s/m^2.5"},
        "motion": case["motion"],
        "drive": "kinematic: slider position and speed set on the state per sample, realised to "
                 "Dynamics; force = the element's record value contact.ball.force.Y",
        "sample_rate": SAMPLE_RATE, "duration": DURATION, "samples": len(t),
        "columns": COLUMNS,
        "ranges": _ranges(d, dd, f),
        "agreement": _agreement(f, law),
        "agreement_hc_form": _agreement(f, K * d**n + B * d**n * dd),
        "spot_checks": spots,
        "generated_by": "tools/make_engine_records.py",
    }
    return (t, d, dd, f), law, sidecar


# --------------------------------------------------------------------------------------------
# Drake
# --------------------------------------------------------------------------------------------

def _drake_model(case):
    from pydrake.geometry import AddContactMaterial, HalfSpace, ProximityProperties, Sphere
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, ContactModel, CoulombFriction
    from pydrake.multibody.tree import PrismaticJoint, SpatialInertia
    from pydrake.systems.framework import DiagramBuilder

    logging.getLogger("drake").setLevel(logging.ERROR)  # its note on deformables: irrelevant here
    R = case["radius"]
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)  # continuous: contact results = the law
    plant.set_contact_model(ContactModel.kPoint)  # no hydroelastic contact
    ball = plant.AddRigidBody("ball", SpatialInertia.SolidSphereWithMass(1.0, R))

    def props(s):
        p = ProximityProperties()
        AddContactMaterial(dissipation=s["hunt_crossley_dissipation"], point_stiffness=s["point_stiffness"],
                           friction=CoulombFriction(s["static_friction"], s["dynamic_friction"]),
                           properties=p)
        return p

    sph, pln = case["surfaces"]["sphere"], case["surfaces"]["plane"]
    plant.RegisterCollisionGeometry(ball, RigidTransform(), Sphere(R), "sphere", props(sph))
    # HalfSpace(): its frame's z = 0 plane, filling z < 0
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(), "plane", props(pln))
    joint = plant.AddJoint(PrismaticJoint("height", plant.world_frame(), ball.body_frame(), [0.0, 0.0, 1.0]))
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return plant, joint, ball, plant.GetMyMutableContextFromRoot(context)


def _drake_eval(plant, joint, ball, ctx, height, speed):
    """Set the joint, evaluate ContactResults: (engine's depth, rate, force on the sphere along +z,
    the pair's reported separation_speed); (nan, rate, 0, nan) when no pair is reported."""
    joint.set_translation(ctx, height)
    joint.set_translation_rate(ctx, speed)
    results = plant.get_contact_results_output_port().Eval(ctx)
    if results.num_point_pair_contacts() == 0:
        return math.nan, -speed, 0.0, math.nan
    info = results.point_pair_contact_info(0)
    sign = 1.0 if info.bodyB_index() == ball.index() else -1.0  # contact_force() is the force on B
    return info.point_pair().depth, -speed, sign * info.contact_force()[2], info.separation_speed()


def record_drake(case=DRAKE_CASE):
    R = case["radius"]
    sph, pln = case["surfaces"]["sphere"], case["surfaces"]["plane"]
    law_args = (sph["point_stiffness"], sph["hunt_crossley_dissipation"],
                pln["point_stiffness"], pln["hunt_crossley_dissipation"])
    plant, joint, ball, ctx = _drake_model(case)
    t = sample_times()
    d_set, dd_set = depth_profile(t, case["motion"])
    rows = [_drake_eval(plant, joint, ball, ctx, R - d, -dd) for d, dd in zip(d_set, dd_set, strict=True)]
    d, dd, f, sep = (np.array(c) for c in zip(*rows, strict=True))
    if np.isnan(d).any():
        raise SystemExit("drake: a sample of the record is out of contact")
    law = drake_force(d, dd, *law_args)
    K, B, n = drake_hc(*law_args)
    k_eff, d_eff = drake_combined(*law_args)

    spots = []
    for x, v in ((0.5e-3, -1.0), (-0.1e-3, 0.0), (0.5e-3, 0.0)):
        ex, ev, ef, es = _drake_eval(plant, joint, ball, ctx, R - x, -v)
        spots.append({"set_depth": x, "engine_depth": None if math.isnan(ex) else ex, "depth_rate": ev,
                      "engine_force": ef, "law_unclipped": k_eff * x * (1.0 + d_eff * v),
                      "law": float(drake_force(x, ev, *law_args)),
                      "pairs_reported": 0 if math.isnan(ex) else 1})
    same = dict(case, surfaces={"sphere": sph, "plane": dict(sph)})
    p2, j2, b2, c2 = _drake_model(same)
    ex, ev, ef, _ = _drake_eval(p2, j2, b2, c2, R - 0.5e-3, -0.02)
    same_args = (sph["point_stiffness"], sph["hunt_crossley_dissipation"]) * 2
    spots.append({"surfaces": "both at the sphere's values", "engine_depth": ex, "depth_rate": ev,
                  "engine_force": ef, "law": float(drake_force(ex, ev, *same_args)),
                  "hc": dict(zip("KBn", drake_hc(*same_args), strict=True))})

    sidecar = {
        "engine": "Drake",
        "engine_version": metadata.version("drake"),
        "python": platform.python_version(),
        "force_element": "MultibodyPlant, continuous (time_step = 0), ContactModel.kPoint: compliant "
                         "point contact with Hunt-Crossley dissipation",
        "geometry": {
            "sphere": {"type": "Sphere", "radius": R, "frame": "body 'ball' on a PrismaticJoint along "
                       "world z whose translation is the centre's height above the plane"},
            "plane": {"type": "HalfSpace", "frame": "world, identity pose: fills z < 0"},
        },
        "surfaces": case["surfaces"],
        "surface_parameter_units": {"point_stiffness": "N/m", "hunt_crossley_dissipation": "s/m",
                                    "friction": "dimensionless"},
        "proximity_properties": {"point_stiffness": "material/point_contact_stiffness",
                                 "hunt_crossley_dissipation": "material/hunt_crossley_dissipation",
                                 "friction": "material/coulomb_friction"},
        "law": "f = k x (1 + d xdot), no contact pair (f = 0) where this is <= 0; "
               "k = k1 k2/(k1+k2), d = k2/(k1+k2) d1 + k1/(k1+k2) d2",
        "combined": {"point_stiffness": k_eff, "hunt_crossley_dissipation": d_eff},
        "hc": {"K": K, "B": B, "n": n},
        "hc_units": {"K": "N/m", "B": "N s/m^2"},
        "motion": case["motion"],
        "drive": "kinematic: joint translation and rate set on the context per sample; depth = the "
                 "point pair's depth, force = the pair's contact_force on the sphere, z component",
        "separation_speed_reported": {
            "max_abs_difference_from_depth_rate": float(np.max(np.abs(sep - dd))),
            "note": "the pair's separation_speed() equals the penetration rate (positive while "
                    "approaching), the opposite of its documented sign, in continuous mode",
        },
        "sample_rate": SAMPLE_RATE, "duration": DURATION, "samples": len(t),
        "columns": COLUMNS,
        "ranges": _ranges(d, dd, f),
        "agreement": _agreement(f, law),
        "agreement_hc_form": _agreement(f, K * d**n + B * d**n * dd),
        "spot_checks": spots,
        "generated_by": "tools/make_engine_records.py",
    }
    return (t, d, dd, f), law, sidecar


# --------------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------------

def write_record(out, name, columns, sidecar, header):
    """``<name>.csv`` with shortest round-trip decimals, and ``<name>.json``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lines = [f"# {h}" for h in header] + [",".join(COLUMNS)]
    lines += [",".join(repr(float(v)) for v in row) for row in zip(*columns, strict=True)]
    (out / f"{name}.csv").write_text("\n".join(lines) + "\n")
    (out / f"{name}.json").write_text(json.dumps(sidecar, indent=2) + "\n")


RECORDERS = {
    "opensim": ("opensim_sphere", record_opensim, [
        "OpenSim HuntCrossleyForce: a sphere (R = 0.05 m) on a ContactHalfSpace; friction off",
        "depth prescribed (4 + 17 Hz); force = the engine's reported contact force on the sphere",
        "parameters and the implied Hunt-Crossley K B n: opensim_sphere.json",
    ]),
    "drake": ("drake_sphere", record_drake, [
        "Drake MultibodyPlant point contact: a sphere (R = 0.05 m) on a HalfSpace; friction off",
        "depth prescribed (4 + 17 Hz); depth and force from the engine's contact results",
        "parameters and the implied Hunt-Crossley K B n: drake_sphere.json",
    ]),
}


def main(argv=None):
    here = Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(here / "data" / "engines"), help="output folder")
    ap.add_argument("--engine", choices=["opensim", "drake", "all"], default="all")
    args = ap.parse_args(argv)
    failed = False
    for key in (["opensim", "drake"] if args.engine == "all" else [args.engine]):
        name, recorder, header = RECORDERS[key]
        columns, law, sidecar = recorder()
        header = [header[0] + f" ({sidecar['engine']} {sidecar['engine_version']})"] + header[1:]
        write_record(args.out, name, columns, sidecar, header)
        agree = sidecar["agreement"]
        print(f"{name}: {sidecar['samples']} samples, K = {sidecar['hc']['K']:.6g}, "
              f"B = {sidecar['hc']['B']:.6g}, n = {sidecar['hc']['n']}; engine vs law: max relative "
              f"difference {agree['max_rel_error']:.2e} (as the source computes it), "
              f"{sidecar['agreement_hc_form']['max_rel_error']:.2e} (as K d^n + B d^n dd)")
        if not max(agree["max_rel_error"], sidecar["agreement_hc_form"]["max_rel_error"]) <= TOLERANCE:
            print(f"{name}: the engine's force differs from the law by more than {TOLERANCE:g}",
                  file=sys.stderr)
            failed = True
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
