"""Command-line options onto diviseme.pipeline.ShotSettings, flag by field.

A flag's destination is the field's flat name (``--start-frame`` -> ``start_frame``,
``--seed`` -> ``living_head.seed``), or ``no_<name>`` for a switch that turns a field off
(``--no-blinks``, ``--no-camera``); settings_from_args picks every one up, so a new
setting is one field in diviseme.pipeline.settings plus one flag. The living head is on by
default where a command writes a shot (generate, say, sync) and off unless --motion where
the paper's generator alone is the default (tracks, compare).
"""

from __future__ import annotations

import argparse

from ..errors import UsageError
from ..pipeline.settings import LivingHead, ShotSettings, Source, build_section, flat_fields

__all__ = ["add_motion_options", "living_head_from_args", "settings_from_args"]


def add_motion_options(p: argparse.ArgumentParser, on_by_default: bool = True) -> None:
    """--emotion, --emotion-marks, --no-blinks, --no-brows, --no-head-motion, --expressiveness,
    --seed, --emotion-set and --motion-parameters, in their own help group; with it
    ``--no-motion``, or ``--motion`` when ``on_by_default`` is False."""
    g = p.add_argument_group("living head (emotion, blinks, brows, head motion; "
                             + ("on by default)" if on_by_default else "off unless --motion)"))
    if not on_by_default:
        g.add_argument("--motion", action="store_true",
                       help="add the living head to the paper's mouth AUs (the options below)")
    g.add_argument("--emotion", default=None, metavar="NAME[:DEGREE]",
                   help="emotion for the whole line, e.g. happy:0.6 (neutral, happy, sad, "
                        "angry, surprised, amused; degree 0..1, default 1)")
    g.add_argument("--emotion-marks", default=None, metavar="FILE",
                   help="timed emotions: a JSON list of {start, end, emotion, degree} or a "
                        "TextGrid with an interval tier named 'emotion' (labels like happy:0.6)")
    g.add_argument("--no-blinks", action="store_true", help="no automatic blinks")
    g.add_argument("--no-brows", action="store_true", help="no brow raises on stressed syllables")
    g.add_argument("--no-head-motion", action="store_true",
                   help="no idle sway or nods (no joint rotations in the layer)")
    if on_by_default:
        g.add_argument("--no-motion", action="store_true",
                       help="speech only: the mouth AUs alone, as the paper's generator makes them")
    g.add_argument("--expressiveness", type=float, default=1.0, metavar="0..2",
                   help="scale of brow raises, nods and sway (default 1; 0 keeps the head still)")
    g.add_argument("--seed", type=int, default=0,
                   help="seed of the blink and sway randomness (default 0): same seed, same layer")
    g.add_argument("--emotion-set", default=None, metavar="FILE",
                   help="a diviseme.EmotionSet JSON file instead of the bundled emotions")
    g.add_argument("--motion-parameters", default=None, metavar="FILE",
                   help="a diviseme.MotionParameters JSON file instead of the bundled one")


def _value(args: argparse.Namespace, name: str):
    """The option for flat setting ``name``: ``args.name``, or not ``args.no_name``; else absent."""
    if hasattr(args, name):
        return getattr(args, name)
    if hasattr(args, f"no_{name}"):
        return not getattr(args, f"no_{name}")
    return _ABSENT


_ABSENT = object()


def living_head_from_args(args: argparse.Namespace) -> LivingHead:
    """The living-head settings of the options; refuses tuning without --motion where it is off."""
    values = {}
    for name, section in flat_fields().items():
        if section == "living_head" and (value := _value(args, name)) is not _ABSENT:
            values["enabled" if name == "motion" else name] = value
    head = _as_flags(build_section, LivingHead, values)
    if getattr(args, "motion", None) is False:
        from dataclasses import fields

        given = [f"--{f.name.replace('_', '-')}" if not isinstance(f.default, bool)
                 else f"--no-{f.name.replace('_', '-')}"
                 for f in fields(LivingHead)
                 if f.name != "enabled" and getattr(head, f.name) != f.default]
        if given:
            verb = "needs" if len(given) == 1 else "need"
            raise UsageError(f"{', '.join(given)} {verb} --motion (the living head is off by "
                             "default in this command)")
    return head


def settings_from_args(args: argparse.Namespace, source: Source) -> ShotSettings:
    """The shot settings the parsed options describe, with ``source`` as the command read it."""
    values = {}
    for name, section in flat_fields().items():
        if section == "" and (value := _value(args, name)) is not _ABSENT:
            values[name] = value
    values["source"] = source
    values["living_head"] = living_head_from_args(args)
    return _as_flags(ShotSettings.from_flat, values)


def _as_flags(build, *arguments):
    """``build(*arguments)``, its message naming the flag (--seed) where it names a field."""
    from ..errors import InputError

    try:
        return build(*arguments)
    except InputError as exc:
        first, _, rest = exc.message.partition(" ")
        name = first.rsplit(".", 1)[-1]
        if name not in flat_fields():
            raise
        raise UsageError(f"--{name.replace('_', '-')} {rest}") from None
