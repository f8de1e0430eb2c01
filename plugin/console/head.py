"""Write a talking-head UsdSkel asset (the sample head from ICT-FaceKit, a procedural test head, CANDIDE-3), or check, mark, calibrate or bake one.

    diviseme head check HEAD [--mapping M] [--json]     the head validators, with advice
    diviseme head landmarks HEAD [--mapping M] -o LM.usda   find the landmarks
    diviseme head calibrate HEAD --mapping M -o M.json      fit a mapping's gains
    diviseme head bake HEAD --mapping M -o HEAD.usda        the AUs as shapes of their own
    diviseme head cavity HEAD [--mapping M] -o CAV.usda     darken the mouth's inside

With --from-ict DIR, builds the bundled sample head from ICT-FaceKit's five-mesh USD
export in DIR (ict-arkit-parts.usdc, MIT) through the public path: head landmarks, head
calibrate with the arkit mapping, head bake; then keeps the 13 AUs and the living-head
shapes, bakes the mouth's cavity (head cavity), paints its textures (textures/ict_*.jpg, .png) and copies the licence beside it.

Without --from-ict or --from-candide, builds the small procedural test head (numpy +
USD): skeleton root/neck/head/jaw, face, teeth, tongue, eyes and mouth cavity, the 13
mouth AUs plus blinks, brows, smile and frown as BlendShapes, and a procedural skin
texture written beside it (textures/skin.png).

With --from-candide FILE.wfm, converts a CANDIDE-3 wireframe: its animation units
(AUVs and MPEG-4 FAPs) become BlendShapes with sanitised names, its feature points
landmarks; by default the 13 AUs are baked from plugin/data/candide_mapping.json so
the generator drives the head directly (--no-bake-mapping leaves them out).

examples:
  diviseme head --from-ict ../shared/data/heads/ict-facekit -o sample_stages/head/head.usdc
  diviseme head -o procedural/head.usda
  diviseme head --from-candide candide3.wfm -o candide.usda --shape-units
"""

from __future__ import annotations

from pathlib import Path

from .common import info, parser, run


def _body(args) -> int:
    from ..heads.asset import export_stage

    out = Path(args.output)
    if out.suffix not in (".usda", ".usdc", ".usd"):
        from ..errors import UsageError

        raise UsageError(f"-o must end in .usda, .usdc or .usd, not {out.suffix!r}", str(out))
    if args.from_ict:
        from ..heads.ict import build_ict_head

        figures = build_ict_head(args.from_ict, out, log=lambda m: info(args, f"diviseme head: {m}"))
        info(args, f"diviseme head: {out}: ICT-FaceKit, {sum(figures['points'].values())} points "
                   f"in {len(figures['points'])} meshes, {figures['shapes']} blendshapes")
        return 0
    if args.from_candide:
        from ..heads.candide import candide_stage, load_mapping, read_wfm

        model = read_wfm(args.from_candide)
        mapping = load_mapping(args.mapping) if args.mapping else None
        stage = candide_stage(
            model, shape_units=args.shape_units, bake_mapping=args.bake_mapping, mapping=mapping
        )
        export_stage(stage, out)
        info(
            args,
            f"diviseme head: {out}: CANDIDE-3, {len(model.vertices)} points, "
            f"{len(model.triangles)} triangles",
        )
        return 0
    from ..heads.sample import write_head

    figures = write_head(out, texture=not args.no_texture)
    info(
        args,
        f"diviseme head: {out}: {sum(figures['points'].values())} points in "
        f"{len(figures['points'])} meshes, {figures['shapes']} blendshapes",
    )
    return 0


#: ``diviseme head SUB ...`` -> module under diviseme.console
SUBCOMMANDS = {"check": "head_check", "landmarks": "head_landmarks", "bake": "head_bake",
               "calibrate": "head_calibrate", "cavity": "head_cavity"}


def main(argv: list[str] | None = None) -> int:
    if argv and argv[0] in SUBCOMMANDS:
        import importlib

        module = importlib.import_module(f"diviseme.console.{SUBCOMMANDS[argv[0]]}")
        return module.main(argv[1:])
    p = parser("head", __doc__)
    p.add_argument("-o", "--output", required=True, help="the head asset to write (.usda/.usdc)")
    p.add_argument("--from-candide", metavar="WFM", help="convert this CANDIDE-3 .wfm model")
    p.add_argument("--from-ict", metavar="DIR",
                   help="build the sample head from ICT-FaceKit's USD export in DIR")
    p.add_argument(
        "--shape-units", action="store_true", help="CANDIDE: add its shape units as BlendShapes too"
    )
    p.add_argument(
        "--bake-mapping",
        dest="bake_mapping",
        action="store_true",
        default=True,
        help="CANDIDE: add the 13 AUs baked from the mapping (default)",
    )
    p.add_argument(
        "--no-bake-mapping",
        dest="bake_mapping",
        action="store_false",
        help="CANDIDE: only CANDIDE's own units",
    )
    p.add_argument("--mapping", help="CANDIDE: a mapping file instead of the bundled one")
    p.add_argument(
        "--no-texture", action="store_true", help="procedural head: do not (re)write textures/skin.png"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no status line")
    args = p.parse_args(argv)
    return run("head", _body, args)
