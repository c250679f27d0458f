"""The force-stability grid: 2-50 N on walls of 0.1x-30x the nominal modulus,
on both shipped robots and both force scenarios, at 1 kHz; its corners at a
500 Hz controller; 25 N with the wall 1 cm nearer and 2 cm farther than the
controllers believe. tests/test_force_stability.py judges every point;
docs/make_impact_plot.py plots their first contacts.

50 N on the 0.1x wall is left out: there the press depth (about 2.4 mm
sqrt((f / 10 N) / (E / E0)), 17 mm) exceeds the 15 mm tip, whose whole
sphere sinks in.
"""

from drake_control import WallConfig

E0 = WallConfig().hydroelastic_modulus
DURATION = 6.0
SCENARIOS = ("force-direct", "force-parallel")
ROBOT_NAMES = ("arm6", "planar2")


def _points(forces, moduli, extra=None, suffix=""):
    return [
        (
            name,
            robot,
            force,
            modulus,
            dict(extra or {}),
            f"{name}-{robot}-{force}N-x{modulus}{suffix}",
        )
        for name in SCENARIOS
        for robot in ROBOT_NAMES
        for force in forces
        for modulus in moduli
        if not (force == 50 and modulus == 0.1)
    ]


POINTS = (
    _points((2, 10, 25, 50), (0.1, 1, 30))
    + _points((2, 50), (30,), {"control_period": 2e-3}, "-500Hz")
    + [
        point
        for offset in (-0.01, 0.02)
        for point in _points((25,), (1,), {"offset": offset}, f"-offset{offset:+g}")
    ]
)
"""(scenario, robot, force [N], modulus / E0, extra settings, id) of every point."""


def config(name, robot, force, modulus, extra, duration=DURATION):
    """The ScenarioConfig of a grid point."""
    from drake_control import load_scenario

    extra = dict(extra)
    wall = WallConfig(hydroelastic_modulus=E0 * modulus, offset=extra.pop("offset", 0.0))
    return load_scenario(
        name, robot=robot, force_reference=float(force), wall=wall, duration=duration, **extra
    )
