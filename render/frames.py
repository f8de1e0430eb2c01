"""The render loop: pose, render, write one EXR per frame; resumable, with progress."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from diviseme import __version__, interrupts
from diviseme.errors import DivisemeError, InputError, RenderError
from diviseme.framerate import format_fps
from diviseme.interrupts import Interrupted

from . import colorspace, exr, exr_header
from .overlap import FrameWriter
from .patterns import output_pattern
from .variants import Choice, activate


@dataclass
class Settings:
    """One render's settings; ``spp`` and ``denoise`` left at None are the review preset's
    (render/quality.json), as the command's defaults are; ``spp`` given alone is undenoised."""

    width: int = 640
    height: int = 480
    spp: int | None = None
    seed: int = 0
    compression: str = "zip"
    camera: str | None = None
    denoise: bool | None = None
    keep_raw: bool = True  # with denoise: the undenoised beauty as the EXR's ``raw`` layer
    colorspace: str | None = None  # colorspaces.json's name; None: its default, lin_rec709
    conform: str = "expandAperture"  # UsdRenderSettings' aspectRatioConformPolicy
    threads: int | None = None  # Dr.Jit worker threads; None: every core (render-review.md)
    aov_spp: int | None = None  # the depth, normal and albedo layers' samples; None: spp
    denoiser_quality: str | None = None  # OIDN's high/balanced/fast; None: quality.json's

    def __post_init__(self):
        if self.spp is None or self.denoise is None:
            from .quality import render_settings

            preset = render_settings(None, self.spp, self.denoise)
            if self.aov_spp is None:
                self.aov_spp = preset["aov_spp"]
            if self.denoiser_quality is None:
                self.denoiser_quality = preset["denoiser_quality"]
            self.spp, self.denoise = preset["spp"], preset["denoise"]

    @property
    def layer_spp(self) -> int:
        """Samples per pixel of the depth, normal and albedo layers (at most ``spp``)."""
        return min(self.spp, self.aov_spp) if self.aov_spp else self.spp


@dataclass
class KernelStats:
    """Dr.Jit kernel launches of one frame: how many were compiled and how many reused."""

    launched: int = 0
    compiled: int = 0
    reused: int = 0  # found in the in-memory cache
    from_disk: int = 0  # found in Dr.Jit's on-disk cache

    @classmethod
    def collect(cls, jit: bool) -> KernelStats:
        if not jit:
            return cls()
        import drjit as dr

        stats = cls()
        for k in dr.kernel_history():
            if k.get("type") != dr.KernelType.JIT:
                continue
            stats.launched += 1
            if k.get("cache_hit"):
                stats.reused += 1
            elif k.get("cache_disk"):
                stats.from_disk += 1
            else:
                stats.compiled += 1
        return stats


def check_frames(frames: list[int], start: float, end: float, has_range: bool) -> None:
    if not frames:
        raise InputError("no frames to render")
    if has_range:
        outside = [f for f in frames if f < start or f > end]
        if outside:
            import fileseq

            raise InputError(f"--frames {fileseq.FrameSet(frames).frange}: frame {outside[0]} "
                             f"is outside the shot, which runs {start:g}-{end:g} "
                             f"({len(outside)} of {len(frames)} frames are); pass --frames "
                             f"within {start:g}-{end:g}")


def check_writable(folder: Path) -> None:
    """Try a file in ``folder``; a folder made for the try is removed again (the first frame
    makes it for good), so a render that fails leaves no empty output folder."""
    from diviseme.atomic import make_folders, remove_empty

    made: list[Path] = []
    try:
        made = make_folders(folder)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".diviseme-write-test."):
            pass
    except OSError as exc:
        raise RenderError(f"cannot write frames here: {exc.strerror}", str(folder)) from None
    except DivisemeError as exc:
        raise RenderError(f"cannot write frames here: {exc.message}", exc.where) from None
    finally:
        remove_empty(made)


def _depth_to_z(distance: np.ndarray, fov_x_deg: float, near: float) -> np.ndarray:
    """Mitsuba's depth AOV is the ray's distance from where it starts, on the near clipping
    plane (Mitsuba 3's perspective sensor moves the ray origin there); EXR depth is
    camera-space Z from the eye: distance times the ray's cosine, plus the near distance."""
    h, w = distance.shape
    tx = math.tan(math.radians(fov_x_deg) / 2)
    ty = tx * h / w
    x = ((np.arange(w) + 0.5) / w * 2 - 1) * tx
    y = ((np.arange(h) + 0.5) / h * 2 - 1) * ty
    cos = 1.0 / np.sqrt(1.0 + x[None, :] ** 2 + y[:, None] ** 2)
    return np.where(distance > 0, distance * cos + near, 0.0).astype(np.float32)


@contextmanager
def _thread_count(threads: int | None):
    """Dr.Jit's worker threads set for one render and put back after it (None: unchanged).
    One thread makes the renderer's second noise pattern rarer (docs/render-review.md)."""
    if not threads:
        yield
        return
    import drjit as dr

    before = dr.thread_count()
    dr.set_thread_count(threads)
    try:
        yield
    finally:
        dr.set_thread_count(before)


class FrameRenderer:
    """One shot's scene in one variant; ``render(frame)`` returns the layers and stats."""

    def __init__(self, stage_path, settings: Settings, choice: Choice,
                 warn: Callable[[str], None] | None = None, stage=None):
        activate(choice)
        import drjit as dr

        from .scene import ShotScene

        self.choice = choice
        self.settings = settings
        self.jit = not choice.variant.startswith("scalar")
        if self.jit:
            dr.set_flag(dr.JitFlag.KernelHistory, True)
            dr.kernel_history()  # start from an empty history
        t = time.perf_counter()
        self.shot = ShotScene(stage_path, settings.width, settings.height, settings.spp,
                              settings.camera, warn, stage=stage, conform=settings.conform)
        self.space = colorspace.resolve(settings.colorspace)
        self.standard = exr_header.standard_attributes(
            self.shot.view, self.shot.to_render, settings.width, settings.height, self.space,
            f"diviseme {__version__}", exr_header.cap_date())
        self.denoiser = None
        if settings.denoise:
            from .denoise import for_render

            self.denoiser = for_render(choice.variant, settings.width, settings.height,
                                       self.shot.scene.sensors()[0], settings.denoiser_quality)
        self.build_seconds = time.perf_counter() - t
        self.denoise_seconds = 0.0  # of the last frame
        self.seconds: dict[str, float] = {}  # the last frame's phases: pose, beauty, layers

    def render(self, frame: float, rest: bool = False) -> tuple[dict, KernelStats]:
        import mitsuba as mi

        t = time.perf_counter()
        self.shot.pose(frame, rest=rest)
        interrupts.check()  # Mitsuba clears a cancel at the start of a frame: look first
        shot, seed = self.shot, self.settings.seed
        with _thread_count(self.settings.threads if self.jit else None):
            t1 = time.perf_counter()
            beauty = np.array(mi.render(shot.scene, seed=seed, spp=self.settings.spp),
                              dtype=np.float32)
            self._check_stopped()
            interrupts.check()  # a stop asked for between the two renders
            t2 = time.perf_counter()
            aov = np.array(mi.render(shot.scene, integrator=shot.aov_integrator, seed=seed,
                                     spp=self.settings.layer_spp), dtype=np.float32)
            self._check_stopped()
        self.seconds = {"pose": t1 - t, "beauty": t2 - t1, "layers": time.perf_counter() - t2}
        stats = KernelStats.collect(self.jit)
        # The beauty's R G B A; the aov integrator's depth, normal XYZ, albedo RGB.
        layers = {"RGBA": beauty[:, :, 0:4],
                  "depth": _depth_to_z(aov[:, :, 0], shot.view.fov_x_deg, shot.view.near),
                  "normal": aov[:, :, 1:4], "albedo": aov[:, :, 4:7]}
        if self.denoiser is not None:
            from .denoise import denoise_layers

            t = time.perf_counter()
            layers = denoise_layers(layers, self.denoiser, self.settings.keep_raw)
            self.denoise_seconds = time.perf_counter() - t
        for name in ("RGBA", "raw", "albedo"):  # colour, not data: depth and normals stay
            if name in layers:
                converted = layers[name].copy()
                converted[..., :3] = self.space.convert(layers[name][..., :3])
                layers[name] = converted
        return layers, stats

    def _check_stopped(self) -> None:
        """Mitsuba saw a Ctrl-C during the frame and stopped it part-way: never write it."""
        if (self.shot.scene.integrator().should_stop()
                or self.shot.aov_integrator.should_stop()):
            raise Interrupted(interrupts.requested() or signal.SIGINT)

    def cancel(self) -> None:
        """Stop the frame being rendered part-way (from another thread; it is then abandoned)."""
        self.shot.scene.integrator().cancel()
        self.shot.aov_integrator.cancel()

    def metadata(self, frame: float, stats: KernelStats, seconds: float) -> dict:
        shot = self.shot
        meta = {
            **self.standard,
            "stage": str(shot.path), "shot": shot.name, "frame": int(frame),
            "timeCode": float(frame), "framesPerSecond": shot.fps, "fps": format_fps(shot.fps),
            "variant": self.choice.variant, "spp": self.settings.spp,
            "aovSpp": self.settings.layer_spp, "seed": self.settings.seed,
            "threads": self.settings.threads or 0,  # 0: every core
            "denoised": self.denoiser is not None,
            "camera": shot.view.source, "lights": shot.light_source,
            "colorSpace": f"{self.space.ocio} ({self.space.description})",
            "depthUnits": "metres, camera-space Z; 0 where nothing was hit",
            "renderSeconds": round(seconds, 4),
            "jitKernels": stats.launched, "jitKernelsCompiled": stats.compiled,
            "jitKernelsReused": stats.reused + stats.from_disk,
        }
        if self.denoiser is not None:
            meta["denoiser"] = self.denoiser.name
            meta["rawLayer"] = "raw" if self.settings.keep_raw else ""
        for name, value in shot.weights(frame).items():
            meta[f"au/{name}"] = value
        return meta


@dataclass
class Progress:
    """A tqdm bar on a terminal, one plain line a frame elsewhere (tqdm redraws with carriage
    returns, which a farm's log keeps as noise); nothing when quiet or streamless."""

    total: int
    quiet: bool = False
    stream: object = field(default_factory=lambda: sys.stderr)
    done: int = 0
    seconds: list[float] = field(default_factory=list)
    bar: object = None

    def step(self, frame: int, seconds: float, note: str = "") -> None:
        self.done += 1
        self.seconds.append(seconds)
        if self.quiet or self.stream is None:
            return
        if getattr(self.stream, "isatty", lambda: False)():
            if self.bar is None:
                from tqdm import tqdm

                self.bar = tqdm(total=self.total, file=self.stream, desc="diviseme render",
                                unit="frame", dynamic_ncols=True)
            self.bar.set_postfix_str(f"frame {frame}{note}", refresh=False)
            self.bar.update(1)
            if self.done == self.total:
                self.close()
            return
        steady = self.seconds[1:] or self.seconds  # the first frame compiles the kernels
        per = sum(steady) / len(steady)
        left = per * (self.total - self.done)
        eta = f"{int(left // 60)}:{int(left % 60):02d}"
        print(f"frame {frame} ({self.done}/{self.total}) {seconds:.2f} s, {per:.2f} s/frame, "
              f"{eta} left{note}", file=self.stream, flush=True)


    def close(self) -> None:
        """End the bar's line (a render stopped early: the line that says so goes below it)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None


@dataclass
class Result:
    written: list[Path]
    skipped: list[Path]
    variant: str
    build_seconds: float = 0.0
    frame_seconds: list[float] = field(default_factory=list)
    kernels: list[KernelStats] = field(default_factory=list)


def render_frames(stage_path: str | os.PathLike, out_dir: str | os.PathLike, frames: list[int],
                  settings: Settings, choice: Choice, resume: bool = False, quiet: bool = False,
                  log: Callable[[str], None] | None = None, stage=None,
                  progress_stream=None) -> Result:
    """Render ``frames`` of a shot stage to ``out_dir/<shot>.<frame>.exr``, or to the frame
    pattern ``out_dir`` is (``renders/say.####.exr``: render/patterns.py).

    ``stage`` is the stage already open (opened here when None); progress goes to
    ``progress_stream`` (None: nowhere), status lines to ``log``.
    """
    from .scene import open_stage, shot_name

    log = log or (lambda msg: None)
    stage_path = Path(stage_path)
    stage = stage if stage is not None else open_stage(stage_path)
    check_frames(frames, stage.GetStartTimeCode(), stage.GetEndTimeCode(),
                 stage.HasAuthoredTimeCodeRange())
    shot = shot_name(stage_path)
    pattern = output_pattern(out_dir, shot)
    check_writable(pattern.folder)
    todo, skipped = [], []
    for f in frames:
        path = pattern.path(f)
        if resume and exr.is_complete(path) and _same_size(path, settings):
            skipped.append(path)
        else:
            todo.append(f)
            for stale in pattern.folder.glob(f".{path.stem}.*.tmp.exr"):  # a killed render's
                stale.unlink(missing_ok=True)
    result = Result([], skipped, choice.variant)
    if skipped:
        log(f"resume: {len(skipped)} complete frame(s) kept, {len(todo)} to render")
    if not todo:
        return result
    before = interrupts.status()
    try:
        # Mitsuba works in a thread of its own, so a signal is answered while a frame renders
        return interrupts.beside_main(lambda: _render_todo(stage_path, stage, todo, pattern,
                                                           settings, choice, quiet, log,
                                                           progress_stream, result))
    finally:
        interrupts.note(before)


def _render_todo(stage_path, stage, todo, pattern, settings, choice, quiet, log,
                 progress_stream, result: Result) -> Result:
    """The frames to render, one after the other; a stop asked for is honoured between
    frames (the frame in flight is abandoned), with every frame written before it whole."""
    asked = len(todo) + len(result.skipped)
    kept = f" ({len(result.skipped)} kept from before)" if result.skipped else ""

    def counted(frame=None, abandoned=None):
        after = f"after frame {frame}" if frame is not None else "before the first frame"
        gone = f", frame {abandoned} abandoned" if abandoned is not None else ""
        return (f"{after}{gone}; {len(result.written)} of {asked} frames written{kept}")

    interrupts.note(counted())
    renderer = FrameRenderer(stage_path, settings, choice, warn=log, stage=stage)
    result.build_seconds = renderer.build_seconds
    log(f"variant {choice.variant} ({choice.reason}); camera: {renderer.shot.view.source}; "
        f"lights: {renderer.shot.light_source}; scene built in {renderer.build_seconds:.2f} s")
    progress = Progress(len(todo), quiet, progress_stream)
    last: list[int] = []  # the last frame written
    with FrameWriter() as writer, interrupts.on_request(renderer.cancel), \
            contextlib.ExitStack() as closing:
        closing.callback(progress.close)
        for f in todo:
            if interrupts.requested():
                writer.wait()
                raise Interrupted(interrupts.requested(), counted(last[-1] if last else None))
            t = time.perf_counter()
            try:
                layers, stats = renderer.render(f)
            except Interrupted as stop:
                writer.wait()
                raise Interrupted(stop.signum, counted(last[-1] if last else None, f)) from None
            if interrupts.requested():  # came while the frame rendered: Mitsuba may have cut it
                writer.wait()
                raise Interrupted(interrupts.requested(),
                                  counted(last[-1] if last else None, f))
            seconds = time.perf_counter() - t
            meta = renderer.metadata(f, stats, seconds)
            note = ""
            if renderer.jit:
                note = f", kernels {stats.compiled} compiled / {stats.reused + stats.from_disk} reused"
            if renderer.denoiser is not None:
                note += f", denoised in {renderer.denoise_seconds:.2f} s"

            target = pattern.path(f)

            def write(target=target, layers=layers, meta=meta):
                return exr.write_frame(target, layers, meta, settings.compression)

            def done(path, f=f, seconds=seconds, stats=stats, note=note):
                result.written.append(path)
                result.frame_seconds.append(seconds)
                result.kernels.append(stats)
                last.append(f)
                interrupts.note(counted(f))
                progress.step(f, seconds, note)

            writer.submit(write, done)
    return result


def _same_size(path: Path, settings: Settings) -> bool:
    """Whether a frame on disk has this render's size and samples per pixel (resume keeps it)."""
    header = exr.read_header(path)
    lo, hi = header["dataWindow"]
    return ((int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1)) == (settings.width, settings.height)
            and header.get("spp") == settings.spp)
