"""Picks the Mitsuba variant (cuda > llvm > scalar), probing JIT back-ends in a child process.

Dr.Jit 1.5's LLVM back-end aborts the whole process (not an exception) with LLVM 14-16, and
only on the kernels a render compiles (a one-line kernel runs), so a back-end is only ever
tried first in a throw-away interpreter that renders a tiny scene of the kind a shot makes:
the path integrator and the aov one, a principled two-sided BSDF, an area light and a triangle
mesh. The verdict is cached per LLVM library (its path, size and modification time) in
the user's cache folder (render/llvm_cache.py). When the library Dr.Jit would load by
default is too old but a newer one is installed, ``DRJIT_LIBLLVM_PATH`` is pointed at the
newer one before Mitsuba starts; when none works, renders fall back to scalar_rgb with one
line naming the LLVM found and the package that fixes it.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from functools import cache

from diviseme.errors import RenderError

ORDER = ("cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
MIN_LLVM = 17  # Dr.Jit 1.5 aborts with 14, 15 and 16

FIX = "libllvm19"  # the Debian/Ubuntu package whose LLVM Dr.Jit 1.5 runs

_PROBE = """
import os, sys
import mitsuba as mi
mi.set_variant(sys.argv[1])
import drjit as dr
if sys.argv[1].startswith('llvm'):
    loaded = [line.split()[-1] for line in open('/proc/self/maps')
              if 'libLLVM' in line.split()[-1]] if os.path.exists('/proc/self/maps') else []
    # said before the render: an LLVM that aborts it has been named already
    print('llvm', '.'.join(map(str, dr.detail.llvm_version())), loaded[0] if loaded else '',
          flush=True)
props = mi.Properties()
props['bsdf'] = mi.load_dict({'type': 'twosided', 'material': {
    'type': 'principled', 'base_color': {'type': 'rgb', 'value': [0.8, 0.5, 0.4]}}})
mesh = mi.Mesh('probe', 3, 1, props=props, has_vertex_normals=True)
p = mi.traverse(mesh)
p['vertex_positions'] = type(p['vertex_positions'])([-1, -1, 0, 1, -1, 0, 0, 1, 0])
p['vertex_normals'] = type(p['vertex_normals'])([0, 0, 1] * 3)
p['faces'] = type(p['faces'])([0, 1, 2])
p.update()
T = mi.ScalarTransform4f
scene = mi.load_dict({
    'type': 'scene',
    'integrator': {'type': 'path', 'max_depth': 6, 'hide_emitters': True},
    'sensor': {'type': 'perspective', 'fov': 40,
               'to_world': T().look_at(origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0]),
               'film': {'type': 'hdrfilm', 'width': 8, 'height': 8, 'pixel_format': 'rgba',
                        'rfilter': {'type': 'box'}},
               'sampler': {'type': 'independent', 'sample_count': 2}},
    'light': {'type': 'rectangle', 'to_world': T().translate([0, 0, 3]),
              'emitter': {'type': 'area', 'radiance': {'type': 'rgb', 'value': [4, 4, 4]}}},
    'ambient': {'type': 'constant', 'radiance': {'type': 'rgb', 'value': [0.1, 0.1, 0.1]}},
    'face': mesh,
})
import numpy as np
img = np.array(mi.render(scene, spp=2))
aovs = np.array(mi.render(scene, spp=2, integrator=mi.load_dict({'type': 'aov',
                                                                'aovs': sys.argv[2]})))
assert img.shape == (8, 8, 4) and np.isfinite(img).all() and img[..., :3].max() > 0, img.shape
assert aovs.shape == (8, 8, 7) and np.isfinite(aovs).all(), aovs.shape
print('ok')
"""


@dataclass(frozen=True)
class Choice:
    variant: str
    reason: str


def _llvm_major(path: str) -> int | None:
    m = re.search(r"libLLVM(?:-|\.so\.)(\d+)", os.path.basename(path))
    return int(m.group(1)) if m else None


def newest_llvm() -> str | None:
    """The newest installed libLLVM that Dr.Jit 1.5 can use, if any."""
    from .llvm_cache import installed

    found = [(_llvm_major(p), p) for p in installed()]
    usable = sorted((v, p) for v, p in found if v is not None and v >= MIN_LLVM)
    return usable[-1][1] if usable else None


def gpu_present() -> bool:
    """A cheap first look for an NVIDIA driver before anything touches CUDA."""
    if os.path.exists("/dev/nvidiactl") or os.path.exists("/dev/nvidia0"):
        return True
    return shutil.which("nvidia-smi") is not None and subprocess.run(
        ["nvidia-smi", "-L"], capture_output=True, timeout=10).returncode == 0


@cache
def probe(variant: str, llvm_path: str | None = None) -> tuple[bool, str]:
    """Render a tiny scene in ``variant`` in a child interpreter: (works, what it said).

    For an LLVM variant the child first says ``llvm VERSION PATH`` (the library it loaded),
    which stays in the answer when the render then fails. LLVM verdicts are cached per
    library (llvm_cache.py)."""
    from . import llvm_cache

    key = llvm_cache.key(llvm_path or os.environ.get("DRJIT_LIBLLVM_PATH")) \
        if variant.startswith("llvm") else None
    if key is not None:
        cached = llvm_cache.lookup(key)
        if cached is not None:
            return cached
    verdict = _run_probe(variant, llvm_path)
    if key is not None and "timed out" not in verdict[1]:  # a slow machine is no verdict
        llvm_cache.store(key, verdict)
    return verdict


def _run_probe(variant: str, llvm_path: str | None) -> tuple[bool, str]:
    from .scene import AOVS

    env = dict(os.environ)
    if llvm_path:
        env["DRJIT_LIBLLVM_PATH"] = llvm_path
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE, variant, AOVS], capture_output=True,
                              text=True, timeout=300, env=env)
    except subprocess.TimeoutExpired:
        return False, "the probe timed out"
    said = proc.stdout.strip().splitlines()
    found = next((line for line in said if line.startswith("llvm ")), "")
    old = re.search(r"located LLVM version \((\d+)\) is too old", proc.stderr)
    if old:  # Dr.Jit refuses it before a kernel runs
        return False, f"llvm {old[1]} {llvm_path or ''}".rstrip() + ": too old for Dr.Jit"
    if proc.returncode == 0 and said and said[-1] == "ok":
        return True, found or "ok"
    tail = (proc.stderr or proc.stdout).strip().splitlines()
    why = tail[-1] if tail else f"exit status {proc.returncode}"
    if proc.returncode < 0:
        why = f"the process was killed by signal {-proc.returncode}"
        if "LLVM ERROR" in proc.stderr or "In function: drjit_" in proc.stderr:
            why = "LLVM aborted compiling a render kernel"
    return False, f"{found}: {why}" if found else why


def _llvm_named(said: str) -> str:
    """'llvm 15.0.6 /usr/lib/.../libLLVM-15.so.1: ...' -> 'LLVM 15.0.6 (/usr/lib/...)'."""
    m = re.match(r"llvm (\S+) ?(\S*?):? ", said + " ")
    if not m:
        return "the LLVM found"
    return f"LLVM {m[1]}" + (f" ({m[2]})" if m[2] else "")


def _try_llvm() -> tuple[bool, str]:
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return probe("llvm_ad_rgb", os.environ["DRJIT_LIBLLVM_PATH"])
    ok, said = probe("llvm_ad_rgb")
    if ok:
        return ok, said
    newer = newest_llvm()
    if newer:
        ok2, said2 = probe("llvm_ad_rgb", newer)
        if ok2:
            os.environ["DRJIT_LIBLLVM_PATH"] = newer
            return True, f"{said2} via DRJIT_LIBLLVM_PATH={newer}"
    return False, said


def choose(requested: str | None = None) -> Choice:
    """The variant to use: the requested one (checked), else the fastest that works."""
    import mitsuba as mi

    available = mi.variants()
    if requested:
        if requested not in available:
            raise RenderError(f"Mitsuba variant {requested!r} is not in this build; "
                              f"choose one of {', '.join(v for v in ORDER if v in available)}")
        if requested.startswith("cuda"):
            if not gpu_present():
                raise RenderError(f"variant {requested} needs an NVIDIA GPU with a CUDA driver "
                                  "and none was found here; use llvm_ad_rgb or scalar_rgb")
            ok, said = probe(requested)
            if not ok:
                raise RenderError(f"variant {requested} does not start here: {said}")
        elif requested.startswith("llvm"):
            ok, said = _try_llvm()
            if not ok:
                raise RenderError(f"variant {requested} does not start here: {said}; it needs "
                                  f"libLLVM {MIN_LLVM} or newer (Debian: apt-get install "
                                  f"{FIX}), or use scalar_rgb")
        return Choice(requested, "asked for with --variant")
    if "cuda_ad_rgb" in available and gpu_present():
        ok, said = probe("cuda_ad_rgb")
        if ok:
            return Choice("cuda_ad_rgb", "a CUDA GPU is present")
    if "llvm_ad_rgb" in available:
        ok, said = _try_llvm()
        if ok:
            return Choice("llvm_ad_rgb", f"no usable GPU; LLVM works ({said})")
        return Choice("scalar_rgb", f"no usable GPU, and {_llvm_named(said)} cannot run the "
                                    f"render's kernels ({said.rpartition(': ')[2]}); scalar is "
                                    f"slower: install {FIX} (apt-get install {FIX}) for "
                                    "llvm_ad_rgb")
    return Choice("scalar_rgb", "no usable GPU or LLVM (>= 17) back-end; scalar is slower")


def activate(choice: Choice) -> None:
    """Set the chosen variant in this process."""
    import mitsuba as mi

    mi.set_variant(choice.variant)
    # Mitsuba colours its warnings with ANSI codes even in a log file, and the one a render
    # gives on Ctrl-C ("Received interrupt signal, winding down..") is diviseme's own line.
    mi.set_log_level(mi.LogLevel.Error)
