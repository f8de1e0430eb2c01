"""What a baked head keeps of the mapping it was baked from: the name and its joint names.

``diviseme head bake`` turns a mapping into shapes of the head's own, so a shot needs no
mapping any more; the mapping's name (for the status lines and ``head check``) and its
head-motion joint names (Neck, mixamorig:Head ...) would be lost with it. They are kept
as the SkelRoot's customData ``diviseme:bakedMapping`` ({name, joints}).
"""

from __future__ import annotations

from pxr import Usd, Vt

KEY = "diviseme:bakedMapping"

__all__ = ["KEY", "record_baked", "baked_from"]


def record_baked(root: Usd.Prim, name: str, joints: dict[str, tuple[str, ...]]) -> None:
    """Write the record on the SkelRoot ``root`` (in the stage's edit target)."""
    root.SetCustomDataByKey(f"{KEY}:name", name)
    root.SetCustomDataByKey(f"{KEY}:joints", {motion: Vt.StringArray(list(names))
                                             for motion, names in joints.items()})


def baked_from(root: Usd.Prim) -> tuple[str, dict[str, tuple[str, ...]]] | None:
    """(mapping name, motion joint -> names) of a baked SkelRoot, None when it has none."""
    record = root.GetCustomDataByKey(KEY)
    if not isinstance(record, dict) or not isinstance(record.get("name"), str):
        return None
    joints = record.get("joints") if isinstance(record.get("joints"), dict) else {}
    return record["name"], {str(k): tuple(str(n) for n in v) for k, v in joints.items()
                            if not isinstance(v, (str, bytes))}
