"""Energy conservation for Mitsuba's path mode: its normalized Phong BSDF needs kd + ks <= 1 per channel.

The local model (the seed's) takes any kd and ks, and several canonical scenes use kd + ks > 1. Path mode
renders such a material with kd and ks divided by their largest per-channel sum, the one scaling that keeps
the ratio of diffuse to specular and every hue. :func:`energy_conserving` applies it and says what it did;
``harness render --mode path``, ``harness refs build --mode path`` and the sweep's path configs use it.
"""

from __future__ import annotations

import dataclasses

from harness.scene import model as m

CHANNELS = ("R", "G", "B")


@dataclasses.dataclass(frozen=True)
class EnergyScale:
    """A material whose kd and ks path mode divides by ``factor`` (their sum in ``channel``, > 1)."""

    material: str
    factor: float
    channel: str

    def describe(self, file: str | None = None) -> str:
        """One line: where, what the sum is, what path mode does with it."""
        where = f"{file}: " if file else ""
        return (f"{where}materials.{self.material}: kd + ks = {self.factor:g} > 1 in channel {self.channel}; "
                f"path mode's normalized BSDF needs <= 1, so kd and ks are divided by {self.factor:g}")


def energy_scales(scene: m.Scene) -> list[EnergyScale]:
    """The materials of ``scene`` with kd + ks > 1 in some channel, in the scene's order."""
    scales = []
    for name, mat in scene.materials.items():
        totals = [d + s for d, s in zip(mat.kd, mat.ks, strict=True)]
        total = max(totals)
        if total > 1:
            scales.append(EnergyScale(name, total, CHANNELS[totals.index(total)]))
    return scales


def energy_conserving(scene: m.Scene) -> tuple[m.Scene, list[EnergyScale]]:
    """``scene`` with kd and ks of each material of :func:`energy_scales` divided by its factor, and those.

    The scene is returned unchanged (the same object) when no material needs it.
    """
    scales = energy_scales(scene)
    if not scales:
        return scene, []
    materials = dict(scene.materials)
    for scale in scales:
        mat = materials[scale.material]
        materials[scale.material] = dataclasses.replace(mat, kd=tuple(d / scale.factor for d in mat.kd),
                                                        ks=tuple(s / scale.factor for s in mat.ks))
    return dataclasses.replace(scene, materials=materials), scales
