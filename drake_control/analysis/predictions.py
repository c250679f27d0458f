"""What the chapter predicts for a scenario's closed loop, and the wall's stiffness.

Inverse dynamics makes every axis follow e'' + Kd e' + Kp e = 0 (7.19,
7.40), sampled at the period P as z = exp(s P); the admittance (7.48) has
the pole -F_c / B_c, and pressed on a wall of stiffness k_e (f = k_e x),
B_c s^2 + F_c s + k_e. `contact_stiffness` measures k_e from the
hydroelastic contact surfaces.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.geometry import HydroelasticContactRepresentation
from pydrake.systems.framework import Context

from drake_control.kinematics.task_space import in_task_axes
from drake_control.scenarios.builder import Scenario


@dataclasses.dataclass(frozen=True)
class Prediction:
    """An eigenvalue that the chapter's equations predict."""

    source: str
    """What predicts it, e.g. "7.19 axis 2: s^2 + 80 s + 1600"."""
    eigenvalue: complex
    """z = exp(s P)."""
    multiplicity: int = 1
    """How often the equations have this root: 2 for a double root (7.40's
    s^2 + 2 w s + w^2, critically damped), times the number of self-motions
    for the posture's; `predictions` lists it that many times in a row."""


def contact_stiffness(scenario: Scenario, context: Context, delta: float = 1e-4) -> float:
    """Returns k_e = d f / d x [N/m], the hydroelastic contact's elastic
    stiffness along the wall's normal n at the tool tip's position in `context`.

    The elastic normal force is the integral of the pressure over the
    contact surfaces (SceneGraph's, in polygons), along n; it is differenced
    over a motion of the tool by +-`delta` along n (joint motion J^+ n).
    """
    plant, instance, task = scenario.plant, scenario.robot_instance, scenario.task
    normal = scenario.config.wall.unit_normal
    root = context.Clone()
    plant_context = plant.GetMyMutableContextFromRoot(root)
    q = plant.GetPositions(plant_context, instance)
    model_context = task.model.CreateDefaultContext()
    task.model.SetPositions(model_context, q)
    direction = in_task_axes(task.axes, normal)
    dq = np.linalg.lstsq(task.jacobian(model_context), direction, rcond=None)[0]
    forces = []
    for sign in (1.0, -1.0):
        plant.SetPositions(plant_context, instance, q + sign * delta * dq)
        forces.append(elastic_normal_force(plant, plant_context, normal))
    return float((forces[0] - forces[1]) / (2 * delta))


def elastic_normal_force(plant, plant_context, normal: np.ndarray) -> float:
    """The magnitude of the component along `normal` of every hydroelastic
    contact surface's elastic force, summed [N]."""
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    total = 0.0
    for surface in query.ComputeContactSurfaces(HydroelasticContactRepresentation.kPolygon):
        mesh, pressure = surface.poly_mesh_W(), surface.poly_e_MN()
        force = 0.0
        for f in range(mesh.num_faces()):
            centroid = mesh.element_centroid(f)
            along = mesh.face_normal(f) @ normal
            force += mesh.area(f) * pressure.EvaluateCartesian(f, centroid) * along
        total += abs(force)
    return total


def predictions(scenario: Scenario, period: float, stiffness: float | None) -> list[Prediction]:
    """The eigenvalues the chapter predicts for `scenario`'s law, z = exp(s P),
    a repeated root once per time it repeats (`Prediction.multiplicity`)."""
    controller = scenario.controller
    kp, kd = getattr(controller, "kp", None), getattr(controller, "kd", None)
    out: list[Prediction] = []
    family = _family(scenario)
    if family in ("joint-inverse-dynamics", "task-inverse-dynamics", "force"):
        equation = "7.19" if family == "joint-inverse-dynamics" else "7.40"
        for axis, (p, d) in enumerate(zip(kp, kd, strict=True)):
            out += _sampled(f"{equation} axis {axis}: s^2 + {d:g} s + {p:g}", [1.0, d, p], period)
    posture = getattr(controller, "posture", None)
    if posture is not None and kd is not None and np.ptp(posture.kp) == np.ptp(posture.kd) == 0:
        # q'' = N y_0: each self-motion follows e'' + K_d0 e' + K_p0 e = 0.
        p, d = float(posture.kp[0]), float(posture.kd[0])
        count = scenario.task.model.num_velocities() - scenario.task.num_axes
        source = f"null-space posture ({count} self-motion): s^2 + {d:g} s + {p:g}"
        out += _sampled(source, [1.0, d, p], period, count)
    if family == "force":
        admittance = scenario.admittance
        normal = int(np.flatnonzero(admittance.selection)[0])  # its slot in the surface frame
        mass, damping = float(admittance.mass[normal]), float(admittance.damping[normal])
        source = f"7.48 admittance: -F_c/B_c = -{damping / mass:g} 1/s"
        out += _sampled(source, [mass, damping], period)
        if stiffness is not None and stiffness > 0:
            source = f"7.48 on the wall: {mass:g} s^2 + {damping:g} s + {stiffness:.4g}"
            out += _sampled(source, [mass, damping, stiffness], period)
    return out


def _sampled(source: str, polynomial, period: float, copies: int = 1) -> list[Prediction]:
    """The predictions z = exp(s P) of the roots s of `polynomial` (highest
    power first, degree 1 or 2), each `copies` times; a double root (the
    discriminant below 1e-9 of b^2: np.roots splits it by ~1e-8) as one root
    of multiplicity 2."""
    if len(polynomial) == 3 and abs(polynomial[1] ** 2 - 4 * polynomial[0] * polynomial[2]) <= (
        1e-9 * polynomial[1] ** 2
    ):
        roots = [(-polynomial[1] / (2 * polynomial[0]), 2)]
    else:
        roots = [(s, 1) for s in np.roots(polynomial)]
    out = []
    for s, multiplicity in roots:
        z = complex(np.exp(s * period))
        out += [Prediction(source, z, multiplicity * copies)] * (multiplicity * copies)
    return out


def _family(scenario: Scenario) -> str:
    if scenario.sensor is not None:
        return "force"
    return scenario.config.controller


def surface_following(mass: float, damping: float, stiffness: float, frequency: float) -> complex:
    """The force error per displacement of a face moving along its normal at
    `frequency` [Hz], [N/m]: with the admittance (7.48) on the surface, B_c
    x'' + F_c x' = f_r - f and f = k_e (x - s), the error f - f_r follows the
    face's displacement s as -k_e (B_c s^2 + F_c s) / (B_c s^2 + F_c s + k_e)
    at s = j 2 pi `frequency` (the tool following its reference)."""
    s = 2j * np.pi * frequency
    loop = mass * s**2 + damping * s
    return complex(-stiffness * loop / (loop + stiffness))


def force_bandwidth(mass: float, damping: float, stiffness: float) -> float:
    """[Hz] Where the tool's following of a moving face (7.48 on the surface,
    k_e / (B_c s^2 + F_c s + k_e)) falls to 1/sqrt(2): the force loop's bandwidth."""
    low, high = 0.0, 1.0
    while abs(stiffness + surface_following(mass, damping, stiffness, high)) / stiffness > 0.5**0.5:
        high *= 2.0
    for _ in range(60):
        middle = 0.5 * (low + high)
        follows = abs(stiffness + surface_following(mass, damping, stiffness, middle)) / stiffness
        low, high = (middle, high) if follows > 0.5**0.5 else (low, middle)
    return 0.5 * (low + high)
