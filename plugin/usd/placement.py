"""Where a character sits in a shot: /World, the character's prim path, and head asset paths."""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

from pxr import Sdf

from ..errors import StageError
from .pxr_ready import SAMPLE_HEAD_ID, SEARCH_VARIABLE, add_search_path, sample_head_folder

WORLD = Sdf.Path("/World")
#: The bundled head's own file beside it: a crate layer (its arrays are large).
SAMPLE_HEAD_FILE = "head.usdc"
HEAD_COPY_FOLDER = "head"

__all__ = ["WORLD", "SAMPLE_HEAD_ID", "SAMPLE_HEAD_FILE", "SEARCH_VARIABLE", "sample_head_folder",
           "add_search_path",
           "character_path", "copy_head", "head_asset", "author_character", "file_hash"]


def character_path(prim_path: str | None, head_name: str, taken=()) -> Sdf.Path:
    """The character's prim: ``prim_path`` (under /World), else /World/<head's name>.

    ``taken`` holds prim paths the shot already has; a character may not land on or
    under one, nor hold one beneath it.
    """
    text = prim_path if prim_path else f"{WORLD}/{head_name}"
    path = Sdf.Path(text) if Sdf.Path.IsValidPathString(text) else Sdf.Path()
    if path.isEmpty or not path.IsAbsolutePath() or not path.IsPrimPath() \
            or not path.HasPrefix(WORLD) or path == WORLD:
        raise StageError(f"prim path {text!r} is not valid: give an absolute prim path under "
                         f"{WORLD}, such as /World/chars/bob")
    for other in taken:
        other = Sdf.Path(str(other))
        if path.HasPrefix(other) or other.HasPrefix(path):
            raise StageError(f"prim path {text!r} collides with {other} already in the shot; "
                             "give another --prim-path")
    return path


def copy_head(head_path: str | os.PathLike, shot_folder: str | os.PathLike) -> Path:
    """The head's folder copied beside the shot as ``head/``; the copied head's path.

    The folder goes whole (textures and sublayers come along); an existing ``head/`` is
    refused rather than mixed with another head.
    """
    head_path = Path(head_path)
    target = Path(shot_folder) / HEAD_COPY_FOLDER
    if target.exists():
        raise StageError("the shot folder already has a head/ folder; remove it or drop "
                         "--copy-head", str(target))
    shutil.copytree(head_path.parent, target,
                    ignore=shutil.ignore_patterns("*.pyc", "__pycache__", "__init__.py"))
    return target / head_path.name


def head_asset(head_path: str | os.PathLike, shot_folder: str | os.PathLike) -> str:
    """The asset path the shot references the head by.

    The bundled head: its search-path identifier, so the shot opens wherever diviseme is
    installed and wherever the shot folder is moved. Any other head: a path relative to
    the shot (``--copy-head`` first puts a copy beside it).
    """
    from .asset_paths import relative_asset

    head_path = Path(head_path)
    bundled = sample_head_folder()
    if bundled is not None and head_path.parent.is_dir() \
            and os.path.samefile(head_path.parent, bundled) \
            and head_path.name in (SAMPLE_HEAD_FILE, SAMPLE_HEAD_ID):
        return SAMPLE_HEAD_ID
    return relative_asset(head_path, shot_folder)


def author_character(layer: Sdf.Layer, character: Sdf.Path, asset: str,
                     head_prim: Sdf.Path) -> None:
    """/World (an assembly) and the folders to ``character`` (groups) as Xforms; the
    character references the head (a component).

    A reference, not a sublayer: the head's prim tree lands at ``character``, beside any
    other character of the shot.
    """
    for prefix in character.GetPrefixes()[:-1]:
        spec = layer.GetPrimAtPath(prefix)
        if spec is None:
            parent = layer.pseudoRoot if prefix.IsRootPrimPath() \
                else layer.GetPrimAtPath(prefix.GetParentPath())
            spec = Sdf.PrimSpec(parent, prefix.name, Sdf.SpecifierDef, "Xform")
        if not spec.HasInfo("kind"):  # a component may sit only under assemblies and groups
            spec.SetInfo("kind", "assembly" if prefix.IsRootPrimPath() else "group")
    parent = layer.GetPrimAtPath(character.GetParentPath())
    spec = Sdf.PrimSpec(parent, character.name, Sdf.SpecifierDef)
    spec.referenceList.prependedItems.append(Sdf.Reference(asset, head_prim))


def file_hash(path: str | os.PathLike) -> str:
    """``sha256:<hex>`` of a file, for provenance."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return f"sha256:{digest.hexdigest()}"
