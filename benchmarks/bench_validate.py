"""`diviseme validate` on one hour of speech at 24 fps: 86,400 weight samples x 13 AUs.

The stage is a head like the sample one in miniature (a SkelRoot, a skeleton, a face mesh
with the 13 AU blendshapes and landmarks, the database) with a SkelAnimation whose
blendShapeWeights carry one sample a frame for an hour, seeded random values in [0, 1],
and DivisemeSpeechAPI over 36,000 phonemes of 0.1 s. The layer is built with Sdf in a
change block and saved as .usdc; the timing covers opening the file and running every
validator (ours and USD's), as `diviseme validate` does. Target: under 10 s.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import diviseme  # noqa: F401  (registers the schema first)
from diviseme.database import default_database
from diviseme.usd import schema as s
from diviseme.usd.validate.rules import validate_file

FPS = 24
SECONDS = 3600
START = 1001
TARGET_S = 10.0


def build(path: Path, seconds: int = SECONDS) -> int:
    """Write the benchmark stage to ``path``; return the number of weight samples."""
    from pxr import Sdf, Usd, UsdSkel, Vt

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from usd_test_stages import talking_head  # the validator tests' clean head

    db = default_database()
    frames = seconds * FPS + 1
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(FPS)
    stage.SetFramesPerSecond(FPS)
    stage.SetStartTimeCode(START)
    stage.SetEndTimeCode(START + frames - 1)
    skel, _ = talking_head(stage, offset=lambda i: (0, 0.01, 0))
    anim = UsdSkel.Animation.Define(stage, "/Head/Speech")
    anim.CreateBlendShapesAttr(db.au_names)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets(
        [anim.GetPath()])
    anim.GetPrim().ApplyAPI(s.SPEECH_API)

    layer = stage.GetRootLayer()
    weights = np.random.default_rng(7).random((frames, len(db.au_names)), dtype=np.float32)
    n_phones = seconds * 10
    starts = np.arange(n_phones) * 0.1
    cycle = ["p", "A:", "_"]
    with Sdf.ChangeBlock():
        spec = layer.GetPrimAtPath("/Head/Speech")
        values = {
            s.SPEECH_PHONEMES: (Sdf.ValueTypeNames.TokenArray, [cycle[i % 3] for i in range(n_phones)]),
            s.SPEECH_STARTS: (Sdf.ValueTypeNames.DoubleArray, Vt.DoubleArray.FromNumpy(starts)),
            s.SPEECH_ENDS: (Sdf.ValueTypeNames.DoubleArray, Vt.DoubleArray.FromNumpy(starts + 0.1)),
            s.SPEECH_FPS: (Sdf.ValueTypeNames.Double, float(FPS)),
            s.SPEECH_START_FRAME: (Sdf.ValueTypeNames.Int, START),
        }
        for name, (type_name, value) in values.items():
            Sdf.AttributeSpec(spec, name, type_name, Sdf.VariabilityUniform).default = value
        attr = Sdf.AttributeSpec(spec, "blendShapeWeights", Sdf.ValueTypeNames.FloatArray)
        for i in range(frames):
            layer.SetTimeSample(attr.path, START + i, Vt.FloatArray.FromNumpy(weights[i]))
    layer.Save()
    return frames


def _timed(path: Path) -> tuple[float, float]:
    t0 = time.perf_counter()
    findings = validate_file(path)
    everything = time.perf_counter() - t0
    if findings:
        raise SystemExit("bench_validate: the benchmark stage should validate clean:\n"
                         + "\n".join(f.line() for f in findings))
    t0 = time.perf_counter()
    validate_file(path, usd=False)
    return everything, time.perf_counter() - t0


def main() -> dict:
    figures: dict = {"aus": 13, "target_s": TARGET_S}
    with tempfile.TemporaryDirectory() as folder:
        for ext in ("usdc", "usda"):
            path = Path(folder) / f"hour.{ext}"
            t0 = time.perf_counter()
            samples = build(path)
            built = time.perf_counter() - t0
            everything, ours = _timed(path)
            figures["samples"] = samples
            figures[ext] = {
                "build_s": round(built, 3),
                "validate_s": round(everything, 3),
                "validate_diviseme_only_s": round(ours, 3),
                "validate_us_per_sample": round(everything / samples * 1e6, 2),
                "within_target": everything < TARGET_S,
            }
            print(f"validate: {samples} samples x 13 AUs (1 h at {FPS} fps, .{ext}): "
                  f"{everything:.2f} s with USD's validators "
                  f"({figures[ext]['validate_us_per_sample']} us a sample), {ours:.2f} s "
                  f"diviseme only; target {TARGET_S:g} s (stage built in {built:.2f} s)")
    return figures


if __name__ == "__main__":
    main()
