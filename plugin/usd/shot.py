"""The shot stage: a small layer that composes a head, its animation layer, audio and a camera."""

from __future__ import annotations

import contextlib
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from pxr import Gf, Sdf, Usd

from ..atomic import atomic_path
from ..database import default_database
from ..errors import DivisemeError, StageError, describe_os_error
from ..memory import trim_heap
from ..tracks import Tracks
from .anim_layer import LAYER_SUFFIXES, build_anim_layer, export_to, set_timing
from .asset_paths import relative_asset
from .binding import bind_head, used_action_units
from .framing import GATE_MM
from .head_facts import checked_usable, framed_camera
from .layer_format import DEFAULT_LAYER_FORMAT, LAYER_FORMATS, anim_path_for
from .mapping import Mapping
from .open_stage import open_stage
from .placement import (
    SAMPLE_HEAD_FILE,
    WORLD,
    author_character,
    character_path,
    copy_head,
    head_asset,
)
from .validate.gate import refuse_jawless

AUDIO_PRIM = "/World/Audio"
CAMERA_PRIM = "/World/Camera"
AUDIO_SUFFIXES = (".wav", ".mp3", ".ogg", ".flac", ".aiff", ".aif")
HEAD_ENV = "DIVISEME_HEAD"

__all__ = ["ShotPaths", "write_shot", "default_head", "anim_path_for", "relative_asset"]


@dataclass(frozen=True)
class ShotPaths:
    """What write_shot wrote, and what it bound to."""

    shot: Path
    anim: Path
    head: Path
    audio: Path | None
    mapping: str  # how AUs reached the head's shapes: names, DivisemeActionUnitAPI, mapping X
    skeleton: str
    start_frame: int
    end_frame: int
    character: str = ""  # the prim the head is placed at, /World/<name>
    warnings: tuple[str, ...] = ()  # what was written but will not show (head motion, say)


def default_head() -> Path:
    """The bundled sample head: $DIVISEME_HEAD, the checkout's sample_stages, or package data.

    An editable install (and a checkout on sys.path) finds ``sample_stages/head/head.usdc``
    next to the package folder; a wheel carries it as ``diviseme/sample_head/head.usdc``.
    """
    import diviseme

    package = Path(diviseme.__file__).resolve().parent
    candidates = [package.parent / "sample_stages" / "head" / SAMPLE_HEAD_FILE,
                  package / "sample_head" / SAMPLE_HEAD_FILE]
    if os.environ.get(HEAD_ENV):
        candidates.insert(0, Path(os.environ[HEAD_ENV]))
    for path in candidates:
        if path.is_file():
            return path
    raise StageError("the sample head is not installed (looked in "
                     + ", ".join(str(c) for c in candidates)
                     + "); give --head HEAD.usdc, or build one with 'diviseme head -o head.usdc'")


def _author_camera(layer: Sdf.Layer, frame: tuple[Gf.Matrix4d, float, float]) -> None:
    matrix, distance, focal = frame
    cam = Sdf.CreatePrimInLayer(layer, CAMERA_PRIM)
    cam.specifier, cam.typeName = Sdf.SpecifierDef, "Camera"
    values = [
        ("xformOp:transform", Sdf.ValueTypeNames.Matrix4d, matrix, False),
        ("xformOpOrder", Sdf.ValueTypeNames.TokenArray, ["xformOp:transform"], True),
        ("focalLength", Sdf.ValueTypeNames.Float, float(focal), False),
        ("horizontalAperture", Sdf.ValueTypeNames.Float, GATE_MM[0], False),
        ("verticalAperture", Sdf.ValueTypeNames.Float, GATE_MM[1], False),
        ("clippingRange", Sdf.ValueTypeNames.Float2,
         Gf.Vec2f(round(distance * 0.05, 3), round(distance * 20.0, 3)), False),
    ]
    for name, type_name, value, uniform in values:
        spec = Sdf.AttributeSpec(cam, name, type_name,
                                 Sdf.VariabilityUniform if uniform else Sdf.VariabilityVarying)
        spec.default = value


def _author_audio(layer: Sdf.Layer, asset: str, start_frame: int,
                  prim: str = AUDIO_PRIM) -> None:
    audio = Sdf.CreatePrimInLayer(layer, prim)
    audio.specifier, audio.typeName = Sdf.SpecifierDef, "SpatialAudio"
    values = [
        ("filePath", Sdf.ValueTypeNames.Asset, Sdf.AssetPath(asset)),
        ("auralMode", Sdf.ValueTypeNames.Token, "nonSpatial"),
        ("playbackMode", Sdf.ValueTypeNames.Token, "onceFromStart"),
        ("startTime", Sdf.ValueTypeNames.TimeCode, Sdf.TimeCode(start_frame)),
        ("mediaOffset", Sdf.ValueTypeNames.Double, 0.0),
    ]
    for name, type_name, value in values:
        Sdf.AttributeSpec(audio, name, type_name, Sdf.VariabilityUniform).default = value


def _joints_renamed(tracks: Tracks, names: dict[str, str]) -> Tracks:
    """The head motion on the skeleton's own joint names (a mapping's joint names)."""
    from dataclasses import replace

    motion = tracks.joints
    renamed = [names.get(n, n) for n in motion.joint_names]
    if renamed == list(motion.joint_names):
        return tracks
    return replace(tracks, joints=replace(motion, joint_names=renamed))


def _unmoved_joints(tracks: Tracks, rest, shape_map, skeleton: str) -> str | None:
    """A warning when none of the head motion's joints is on the skeleton, else None."""
    wanted = list(tracks.joints.joint_names)
    have = [str(j) for j in rest.names] if rest is not None else []
    if any(j in have for j in wanted):
        return None
    names = ""
    if shape_map.mapping is not None and shape_map.mapping.joints:
        names = "; the mapping's names for them: " + ", ".join(
            sorted({n for ns in shape_map.mapping.joints.values() for n in ns}))
    shown = ", ".join(have[:12]) + (" ..." if len(have) > 12 else "") if have else "none"
    return (f"{skeleton}: no head motion is written: none of its joints ({shown}) is "
            f"{' or '.join(wanted)}{names}; add the skeleton's names to the mapping's "
            "\"joints\" or pass --no-motion")


def _write_pair(pairs) -> None:
    """Export layers to temporary files, then rename them all into place (last first)."""
    target = pairs[0][1]
    try:
        with contextlib.ExitStack() as stack:
            temps = []
            for _, target in pairs:
                temps.append(stack.enter_context(atomic_path(target)))
            for (lyr, target), tmp in zip(pairs, temps):
                export_to(lyr, tmp, target)
    except StageError:
        raise
    except DivisemeError as exc:
        raise StageError(exc.message, exc.where) from None
    except OSError as exc:
        raise StageError(f"cannot write: {describe_os_error(exc)}", str(target)) from None


def _characters(layer: Sdf.Layer) -> list[Sdf.Path]:
    """The prims of a shot layer that reference a head (its characters)."""
    found = []

    def visit(path):
        spec = layer.GetPrimAtPath(path) if path.IsPrimPath() else None
        if spec is not None and spec.referenceList.GetAddedOrExplicitItems():
            found.append(path)

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return found


def _existing_shot(shot: Path, tracks: Tracks) -> tuple[Sdf.Layer, list[Sdf.Path]]:
    """A copy of the shot at ``shot`` to add a character to, and the characters it has."""
    found = Sdf.Layer.FindOrOpen(str(shot)) if shot.is_file() else None
    if found is None:
        raise StageError("--add-to needs an existing shot stage made by diviseme", str(shot))
    if found.defaultPrim != WORLD.name:
        raise StageError(f"its defaultPrim is {found.defaultPrim!r}, not {WORLD.name!r}: make it "
                         "again with this diviseme before adding a character", str(shot))
    if abs(found.timeCodesPerSecond - float(tracks.fps)) > 1e-9:
        raise StageError(f"the shot runs at {found.timeCodesPerSecond:g} fps and the new "
                         f"character at {float(tracks.fps):g}; give --fps "
                         f"{found.timeCodesPerSecond:g}", str(shot))
    layer = Sdf.Layer.CreateAnonymous("shot.usda")
    layer.TransferContent(found)
    return layer, _characters(layer)


def write_shot(tracks: Tracks, out_path: str | os.PathLike, *, head: str | os.PathLike | None = None,
               layer: str | os.PathLike | None = None, audio: str | os.PathLike | None = None,
               text: str = "", mapping: Mapping | str | os.PathLike | None = None,
               camera: bool = True, skel_root: str | None = None, prim_path: str | None = None,
               copy: bool = False, add_to: bool = False,
               provenance: dict | None = None, keys: str = "frames",
               layer_format: str = DEFAULT_LAYER_FORMAT) -> ShotPaths:
    """Write the animation layer and the shot stage that places the head at ``prim_path``.

    The shot's defaultPrim is /World; the head is referenced at ``prim_path`` (default
    /World/<head's prim name>), its animation layer's overs sit under it, the camera and
    audio under /World. ``add_to`` adds the character to the existing shot ``out_path``
    (its animation layer then defaults to SHOT.<name>.anim.<layer_format>); ``copy`` copies the
    head's folder beside the shot. Both files are built in memory first and renamed into
    place together, so a failure leaves neither behind.
    """
    shot = Path(out_path)
    head_path = Path(head) if head is not None else default_head()
    if add_to:
        shot_layer, taken = _existing_shot(shot, tracks)
    else:
        shot_layer, taken = Sdf.Layer.CreateAnonymous("shot.usda"), []
    # one composed head serves the binding, the rest pose and the camera
    head_stage = open_stage(head_path)
    checked_usable(head_stage, str(head_path))  # skipped when these files passed before
    head_prim_name = _head_root_name(head_stage, skel_root)
    character = character_path(prim_path, head_prim_name, taken)
    if layer_format not in LAYER_FORMATS:
        raise StageError(f"layer format {layer_format!r}: use one of {', '.join(LAYER_FORMATS)}",
                         str(shot))
    if add_to and layer is None:
        layer = anim_path_for(shot, layer_format, character.name)
    anim = Path(layer) if layer is not None else anim_path_for(shot, layer_format)
    for path in (shot, anim):
        if path.suffix.lower() not in LAYER_SUFFIXES:
            raise StageError(f"a USD layer must end in {', '.join(LAYER_SUFFIXES)}", str(path))
    if os.path.abspath(shot) == os.path.abspath(anim):
        raise StageError("the shot and its animation layer would be the same file", str(shot))
    if add_to and anim.exists():
        raise StageError("another character's animation layer is already here; give --layer",
                         str(anim))
    db = default_database()
    # the database's AUs, also when the living head adds its own after them (diviseme.motion):
    # a head without blink or brow shapes still speaks
    speech = list(tracks.au_names[:len(db.au_names)]) == db.au_names
    required = used_action_units(db) if speech else list(tracks.au_names)
    binding, shape_map = bind_head(head_path, list(tracks.au_names), required, mapping, skel_root,
                                   stage=head_stage)
    refuse_jawless(head_stage, str(head_path), binding, shape_map)  # the mapping's jaw, exactly
    head_top = binding.skel_root.GetPrefixes()[0]
    audio_path = Path(audio) if audio is not None else None
    if audio_path is not None:
        if not audio_path.is_file():
            raise StageError("no such audio file", str(audio_path))
        if audio_path.suffix.lower() not in AUDIO_SUFFIXES:
            raise StageError(f"audio must be one of {', '.join(AUDIO_SUFFIXES)}", str(audio_path))
    audio_prim = AUDIO_PRIM if not taken else f"{AUDIO_PRIM}_{character.name}"
    weights = shape_map.apply(tracks.weights)
    warnings: list[str] = []
    keyed = None
    if keys == "landmarks":  # keys an animator can edit and re-time, checked against frames
        from .keys import landmark_keys

        keyed = landmark_keys(tracks, weights, shape_map.apply, str(shot),
                              list(shape_map.shape_names))

    joint_rest = None
    if getattr(tracks, "joints", None) is not None:  # head motion: needs the rest pose
        from .joints import skeleton_rest

        joint_rest = skeleton_rest(head_stage, str(binding.skeleton))
        if joint_rest is not None and shape_map.mapping is not None:
            tracks = _joints_renamed(tracks, shape_map.mapping.joints_on(joint_rest.names))
        unmoved = _unmoved_joints(tracks, joint_rest, shape_map, str(binding.skeleton))
        if unmoved:
            warnings.append(unmoved)
    anim_layer = build_anim_layer(
        tracks, skeleton=str(binding.skeleton.ReplacePrefix(head_top, character)),
        shape_names=list(shape_map.shape_names),
        weights=weights, text=text or None,
        audio_prim=audio_prim if audio_path is not None else None,
        add_binding_api=not binding.skeleton_has_binding_api, joint_rest=joint_rest,
        keys=keyed)
    with Sdf.ChangeBlock():
        # The animation layer is opened on its own too (usdview, validators): give it the
        # head's units so it is a well-formed stage by itself.
        anim_layer.pseudoRoot.SetInfo("upAxis", binding.up_axis)
        anim_layer.pseudoRoot.SetInfo("metersPerUnit", binding.meters_per_unit)
        # ... and a default prim of the shot's /World type (an over of no type is not one)
        top = anim_layer.GetPrimAtPath(WORLD)
        if top is not None and not top.typeName:
            top.typeName = "Xform"
        if provenance:
            anim_layer.customLayerData = {"diviseme": provenance}

    with Sdf.ChangeBlock():
        if taken:  # a second character widens the frame range to cover both
            start = min(shot_layer.startTimeCode, float(tracks.start_frame))
            end = max(shot_layer.endTimeCode, float(tracks.end_frame))
            set_timing(shot_layer, tracks)
            shot_layer.startTimeCode, shot_layer.endTimeCode = start, end
        else:
            set_timing(shot_layer, tracks)
            shot_layer.defaultPrim = WORLD.name
            # stage metadata is read from the root layer only: repeat the head's units here
            shot_layer.pseudoRoot.SetInfo("upAxis", binding.up_axis)
            shot_layer.pseudoRoot.SetInfo("metersPerUnit", binding.meters_per_unit)
        shot_layer.subLayerPaths.append(relative_asset(anim, shot.parent))
        if provenance:  # what made each character, by its prim path
            data = dict(shot_layer.customLayerData)
            made = dict(data.get("diviseme", {}))
            made[str(character)] = provenance
            data["diviseme"] = made
            shot_layer.customLayerData = data
    copied = None
    if copy:
        copied = copy_head(head_path, shot.parent if not taken else
                           shot.parent / f"{character.name}")
    try:
        with Sdf.ChangeBlock():
            author_character(shot_layer, character,
                             head_asset(copied or head_path, shot.parent), head_top)
            if audio_path is not None:
                _author_audio(shot_layer, relative_asset(audio_path, shot.parent),
                              tracks.start_frame, audio_prim)
        if camera and not shot_layer.GetPrimAtPath(CAMERA_PRIM):
            frame = framed_camera(head_stage, str(binding.skel_root), binding.up_axis)
            if frame is not None:
                with Sdf.ChangeBlock():
                    _author_camera(shot_layer, frame)
        # the head's stage (its meshes and the checks' arrays) goes back before the crate
        # writer's own buffers come: an hour's peak is the layers alone, not both
        del head_stage
        trim_heap()
        _write_pair(((anim_layer, anim), (shot_layer, shot)))
    except BaseException:
        if copied is not None:
            shutil.rmtree(copied.parent, ignore_errors=True)
        raise
    for target in (anim, shot):
        cached = Sdf.Layer.Find(str(target))
        if cached is not None:
            cached.Reload(True)
    return ShotPaths(shot, anim, head_path, audio_path, shape_map.source,
                     str(binding.skeleton.ReplacePrefix(head_top, character)),
                     tracks.start_frame, tracks.end_frame, str(character), tuple(warnings))


def _head_root_name(stage: Usd.Stage, skel_root: str | None) -> str:
    """The name the character gets by default: the head's top prim (its defaultPrim)."""
    if skel_root and Sdf.Path.IsValidPathString(skel_root):
        return Sdf.Path(skel_root).GetPrefixes()[0].name if Sdf.Path(skel_root).IsAbsolutePath() \
            else "Head"
    default = stage.GetDefaultPrim()
    if default:
        return default.GetName()
    first = next(iter(stage.GetPseudoRoot().GetChildren()), None)
    return first.GetName() if first else "Head"
