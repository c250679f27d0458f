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

from drake_control.scenarios.builder import Scenario


@dataclasses.dataclass(frozen=True)
class Prediction:
    """An eigenvalue that the chapter's equations predict."""

    source: str
    """What predicts it, e.g. "7.19 axis 2: s^2 + 80 s + 1600"."""
    eigenvalue: complex
    """z = exp(s P)."""


def contact_stiffness(scenario: Scenario, context: Context, delta: float = 1e-4) -> float:
    """Returns k_e = d f / d x [N/m], the hydroelastic contact's elastic
    stiffness along the wall's normal at the tool tip's position in `context`.

    The elastic normal force is the integral of the pressure over the
    contact surfaces (SceneGraph's, in polygons); it is differenced over a
    motion of the tool by +-`delta` along x (joint motion J^+ e_x).
    """
    plant, instance, task = scenario.plant, scenario.robot_instance, scenario.task
    root = context.Clone()
    plant_context = plant.GetMyMutableContextFromRoot(root)
    q = plant.GetPositions(plant_context, instance)
    model_context = task.model.CreateDefaultContext()
    task.model.SetPositions(model_context, q)
    direction = np.zeros(task.num_axes)
    direction[task.axes.index("x")] = 1.0
    dq = np.linalg.lstsq(task.jacobian(model_context), direction, rcond=None)[0]
    forces = []
    for sign in (1.0, -1.0):
        plant.SetPositions(plant_context, instance, q + sign * delta * dq)
        forces.append(_elastic_normal_force(plant, plant_context))
    return float((forces[0] - forces[1]) / (2 * delta))


def _elastic_normal_force(plant, plant_context) -> float:
    """The magnitude of the x component of every hydroelastic contact
    surface's elastic force, summed [N]."""
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    total = 0.0
    for surface in query.ComputeContactSurfaces(HydroelasticContactRepresentation.kPolygon):
        mesh, pressure = surface.poly_mesh_W(), surface.poly_e_MN()
        force = 0.0
        for f in range(mesh.num_faces()):
            centroid = mesh.element_centroid(f)
            force += mesh.area(f) * pressure.EvaluateCartesian(f, centroid) * mesh.face_normal(f)[0]
        total += abs(force)
    return total


def predictions(scenario: Scenario, period: float, stiffness: float | None) -> list[Prediction]:
    """The eigenvalues the chapter predicts for `scenario`'s law, z = exp(s P)."""
    controller = scenario.controller
    kp, kd = getattr(controller, "kp", None), getattr(controller, "kd", None)
    out: list[Prediction] = []
    family = _family(scenario)
    if family in ("joint-inverse-dynamics", "task-inverse-dynamics", "force"):
        equation = "7.19" if family == "joint-inverse-dynamics" else "7.40"
        for axis, (p, d) in enumerate(zip(kp, kd, strict=True)):
            for s in np.roots([1.0, d, p]):
                out.append(
                    Prediction(f"{equation} axis {axis}: s^2 + {d:g} s + {p:g}", np.exp(s * period))
                )
    posture = getattr(controller, "posture", None)
    if posture is not None and kd is not None and np.ptp(posture.kp) == np.ptp(posture.kd) == 0:
        # q'' = N y_0: each self-motion follows e'' + K_d0 e' + K_p0 e = 0.
        p, d = float(posture.kp[0]), float(posture.kd[0])
        count = scenario.task.model.num_velocities() - scenario.task.num_axes
        for s in np.roots([1.0, d, p]):
            out.append(
                Prediction(
                    f"null-space posture ({count} self-motion): s^2 + {d:g} s + {p:g}",
                    np.exp(s * period),
                )
            )
    if family == "force":
        admittance = scenario.admittance
        normal = scenario.task.axes.index("x")
        mass = float(admittance.mass[normal])
        damping = float(admittance.damping[normal])
        out.append(
            Prediction(
                f"7.48 admittance: -F_c/B_c = -{damping / mass:g} 1/s",
                complex(np.exp(-damping / mass * period)),
            )
        )
        if stiffness is not None and stiffness > 0:
            for s in np.roots([mass, damping, stiffness]):
                out.append(
                    Prediction(
                        f"7.48 on the wall: {mass:g} s^2 + {damping:g} s + {stiffness:.4g}",
                        complex(np.exp(s * period)),
                    )
                )
    return out


def _family(scenario: Scenario) -> str:
    if scenario.sensor is not None:
        return "force"
    return scenario.config.controller
