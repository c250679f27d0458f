"""MeshCat's sliders and buttons as the source of a scenario's live inputs.

`MeshcatControls` adds a slider per live input (`live_keys`: its unit, range
and step; it starts at the config's value) and the buttons of a session:
tare (where the scenario has one), pause/resume, reset and stop. The
scenario's `LiveInputs` reads the sliders at every poll; `LiveSession` reads
the buttons between the Simulator's steps.
"""

from __future__ import annotations

from collections.abc import Mapping

from pydrake.geometry import Meshcat

from drake_control.scenarios.live import TARE, LiveKey

PAUSE, RESET, STOP = "Pause / resume", "Reset to the start", "Stop"
"""The session's buttons."""
TARE_BUTTON = "Tare the wrist sensor"


class MeshcatControls:
    """The sliders and buttons of a live session in `meshcat`.

    A slider the user has not touched gives the config's value exactly (a
    slider shows its value on its step's grid).
    """

    def __init__(self, meshcat: Meshcat):
        self.meshcat = meshcat
        self.keys: dict[str, LiveKey] = {}
        self._shown: dict[str, float] = {}
        for button in (PAUSE, RESET, STOP):
            meshcat.AddButton(button)

    @staticmethod
    def slider(key: LiveKey) -> str:
        """The slider's name: the key's short label and its unit."""
        return f"{key.label or key.key} [{key.unit}]"

    def start(self, keys: Mapping[str, LiveKey]):
        """Adds the sliders of `keys` (and the tare button), at their defaults."""
        self.keys = dict(keys)
        for key in self.keys.values():
            if key.key == TARE:
                self.meshcat.AddButton(TARE_BUTTON)
                continue
            name = self.slider(key)
            self._shown[key.key] = self.meshcat.AddSlider(
                name, key.low, key.high, key.step, key.default
            )

    def read(self, index: int, time: float, values: dict[str, float]) -> dict[str, float]:
        """The sliders' values (the defaults where untouched) and the tares asked for."""
        out = dict(values)
        for key, shown in self._shown.items():
            value = self.meshcat.GetSliderValue(self.slider(self.keys[key]))
            out[key] = self.keys[key].default if value == shown else value
        if TARE in self.keys:
            out[TARE] = float(self.meshcat.GetButtonClicks(TARE_BUTTON))
        return out

    def clicks(self, button: str) -> int:
        """How often `button` (PAUSE, RESET, STOP) has been clicked."""
        return self.meshcat.GetButtonClicks(button)

    def remove(self):
        """Deletes the sliders and buttons."""
        self.meshcat.DeleteAddedControls()
