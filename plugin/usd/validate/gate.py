"""Refusing stages the commands cannot use: layers that do not compose, heads that cannot be posed or open their jaw.

The head gate runs before every command that reads a head's geometry (generate, measure,
render, web, head landmarks, head calibrate, head bake): what it refuses would otherwise
end in a traceback deep in the posing code, or in a shot that render then refuses.
"""

from __future__ import annotations

from ...errors import StageError
from .arrays import check_listed_shapes, check_mesh_arrays
from .data_prims import check_landmarks
from .findings import Finding
from .integrity import (
    check_finite_geometry,
    check_joint_influences,
    check_listed_targets_active,
    check_mesh_bound,
    check_shapes_listed,
)
from .layers import composition_problems, missing_asset

#: The landmark findings that keep a head from being used (a missing name is measure's concern).
_LANDMARK_CODES = ("ArrayLength", "IndexRange")


def head_errors(stage) -> list[Finding]:
    """The errors of the broken-head checks over every prim of ``stage``."""
    found: list[Finding] = []
    for prim in stage.Traverse():
        kind = prim.GetTypeName()
        if kind == "SkelRoot":
            found += check_shapes_listed(prim)
        found += check_mesh_arrays(prim)
        if kind == "BlendShape" or prim.HasAttribute("points"):
            found += check_finite_geometry(prim)
        if prim.HasAttribute("points"):
            found += check_mesh_bound(prim)
            found += check_joint_influences(prim)
            found += check_listed_targets_active(prim)
            found += check_listed_shapes(prim)
            found += [f for f in check_landmarks(prim) if f.code in _LANDMARK_CODES]
    return [f for f in found if f.is_error]


def refuse_uncomposed(stage, where: str) -> None:
    """StageError naming the first layer (or reference) of ``stage`` that cannot be opened."""
    problems = composition_problems(stage)
    if not problems:
        return
    kind, message = problems[0]
    asset = missing_asset(message)
    more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
    what = f"cannot open {asset}" if asset else message
    raise StageError(f"the stage does not compose: {what} ({kind}){more}; without it the "
                     "animation or the head is missing", where)


def refuse_broken_head(stage, where: str) -> None:
    """StageError naming the first prim that keeps the head from being posed."""
    errors = head_errors(stage)
    if not errors:
        return
    first = errors[0]
    more = (f" (and {len(errors) - 1} more; diviseme validate lists them)" if len(errors) > 1
            else "")
    raise StageError(f"the head cannot be posed: {first.path}: {first.message}{more}", where)


def refuse_jawless(stage, where: str, binding=None, shape_map=None) -> None:
    """StageError when a head cannot open its jaw (diviseme.usd.validate.head_jaw): of
    ``binding`` through ``shape_map`` when given, else of every SkelRoot that binds, by any
    of its shapes; judged at the face's chin landmark (a mesh without landmarks may be no
    face at all; 'head landmarks' finds the chin from the jaw-open motion)."""
    from ..binding import binding_for, find_heads
    from .head_jaw import jaw_problem

    if binding is not None:
        bindings = [binding]
    else:
        try:
            roots = find_heads(stage)
        except StageError:
            return  # no head at all: the commands say so themselves
        bindings = []
        for root in roots:
            try:
                bindings.append(binding_for(stage, root, None))
            except StageError:
                continue
    for bound in bindings:
        problem = jaw_problem(stage, bound, shape_map)
        if problem:
            raise StageError(f"{bound.skel_root}: {problem}", where)


def refuse_unusable(stage, where: str) -> None:
    """The refusals: a stage must compose, its head be posable and able to open its jaw."""
    refuse_uncomposed(stage, where)
    refuse_broken_head(stage, where)
    refuse_jawless(stage, where)


__all__ = ["head_errors", "refuse_broken_head", "refuse_jawless", "refuse_uncomposed",
           "refuse_unusable"]
