"""A stage's UsdRenderSettings: the resolution, camera and aspect-ratio policy it asks for."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from pxr import Usd, UsdGeom, UsdRender

from diviseme.errors import StageError

from .camera import CONFORM_POLICIES


@dataclass(frozen=True)
class StageSettings:
    """What the stage's render settings prim says (None where it says nothing)."""

    path: str | None = None  # the UsdRenderSettings prim; None: the stage has none
    resolution: tuple[int, int] | None = None
    camera: str | None = None
    conform: str = "expandAperture"


def find(stage: Usd.Stage) -> UsdRender.Settings | None:
    """The settings the stage's ``renderSettingsPrimPath`` names, else the first one."""
    named = UsdRender.Settings.GetStageRenderSettings(stage)
    if named:
        return named
    for prim in stage.Traverse():
        if prim.IsA(UsdRender.Settings):
            return UsdRender.Settings(prim)
    return None


def read(stage: Usd.Stage, warn: Callable[[str], None] | None = None) -> StageSettings:
    """The stage's render settings, checked; StageSettings() when it has none."""
    settings = find(stage)
    if settings is None:
        return StageSettings()
    where = str(settings.GetPath())
    resolution = None
    attr = settings.GetResolutionAttr()
    if attr.HasAuthoredValue():
        w, h = (int(v) for v in attr.Get())
        if not (8 <= w <= 16384 and 8 <= h <= 16384):
            raise StageError(f"resolution {w}x{h} must be between 8x8 and 16384x16384 (or "
                             "pass --resolution)", where)
        resolution = (w, h)
    camera = None
    targets = settings.GetCameraRel().GetForwardedTargets()
    if targets:
        prim = stage.GetPrimAtPath(targets[0])
        if not prim or not prim.IsA(UsdGeom.Camera):
            raise StageError(f"its camera {targets[0]} is not a UsdGeom.Camera (or pass "
                             "--camera)", where)
        camera = str(targets[0])
    conform = str(settings.GetAspectRatioConformPolicyAttr().Get() or "expandAperture")
    if conform not in CONFORM_POLICIES:
        if warn:
            warn(f"{where}: aspectRatioConformPolicy {conform} is not followed; the gate is "
                 "expanded to the image (expandAperture)")
        conform = "expandAperture"
    return StageSettings(where, resolution, camera, conform)
