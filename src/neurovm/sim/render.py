"""Pictures of the world: offscreen stills and recordings of motions (for figures only).

Rendering runs in DIRECT mode with PyBullet's software renderer (ER_TINY_RENDERER) and
explicit view and projection matrices, so it works headless; about 17 frames/s at
320x240. Never render while training.
"""

from __future__ import annotations

import itertools
import math
import numbers
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from neurovm.atomic import atomic_path, write_bytes
from neurovm.errors import NeurovmError, show, show_path
from neurovm.sim._pybullet import pb
from neurovm.sim.world import BLOCK_COLOURS, World, block_number

# A camera in front of the arc, a little above it, looking back at the robot.
CAMERA_EYE = (0.0, -0.40, 0.20)  # m
CAMERA_TARGET = (0.0, -0.08, 0.04)  # m
CAMERA_UP = (0.0, 0.0, 1.0)
CAMERA_FOV = 42.0  # degrees, vertical
STRIP_HEIGHT = 64  # px, the start/goal panel under each recorded frame


def checked_side(value: object, name: str) -> int:
    """An image side in pixels: a whole number from 1 to the CLI's bound (fuzz24 C4: "8" and
    1.5 failed inside, -5 in matplotlib, 100000 rendered for minutes; fuzz19 B1)."""
    from neurovm.limits import MAX_RENDER_SIDE
    from neurovm.trace import checked_count

    n = checked_count(value, name, 1)
    if n > MAX_RENDER_SIDE:
        raise ValueError(f"{name} must be at most {MAX_RENDER_SIDE} pixels, got {n}")
    return n


def render_still(world: World, width: int = 320, height: int = 240) -> np.ndarray:
    """The scene as an RGB image, shape [height, width, 3], uint8."""
    from neurovm.sim.world import World

    if not isinstance(world, World):  # (fuzz28 F1: None failed on world.client)
        raise TypeError(f"world must be a World, got {type(world).__name__}")
    width, height = checked_side(width, "width"), checked_side(height, "height")
    view = pb.computeViewMatrix(CAMERA_EYE, CAMERA_TARGET, CAMERA_UP)
    projection = pb.computeProjectionMatrixFOV(
        fov=CAMERA_FOV, aspect=width / height, nearVal=0.01, farVal=3.0
    )
    _, _, rgba, _, _ = pb.getCameraImage(
        width,
        height,
        viewMatrix=view,
        projectionMatrix=projection,
        renderer=pb.ER_TINY_RENDERER,
        flags=pb.ER_NO_SEGMENTATION_MASK,
        physicsClientId=world.client,
    )
    pixels = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
    return np.ascontiguousarray(pixels[:, :, :3])


def towers_strip(
    start_towers: Sequence[Sequence[str]] | None,
    goal_towers: Sequence[Sequence[str]] | None,
    width: int,
    height: int = STRIP_HEIGHT,
) -> np.ndarray:
    """A panel showing start and goal towers as coloured squares, shape [height, width, 3].

    Drawn with matplotlib's Agg backend (headless); each block in its simulation colour,
    with its name, one column per base.
    """
    width, height = checked_side(width, "width"), checked_side(height, "height")
    if start_towers is None and goal_towers is None:  # (fuzz26 A13: a blank strip)
        raise ValueError("towers_strip needs start_towers or goal_towers; both are None")
    panels = [(label, _strip_towers(towers, f"{label}_towers")) for label, towers in
              (("start", start_towers), ("goal", goal_towers)) if towers is not None]
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    dpi = 100
    figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor="white")
    canvas = FigureCanvasAgg(figure)
    for i, (label, towers) in enumerate(panels):
        axes = figure.add_axes((i / len(panels), 0.0, 1 / len(panels), 1.0))
        axes.set_axis_off()
        bases = max(1, len(towers))
        levels = max([3, *(len(tower) for tower in towers)])
        axes.set_xlim(-0.5, bases + 0.5)
        axes.set_ylim(-0.6, levels + 0.9)
        axes.text(bases / 2, levels + 0.35, label, ha="center", va="center", fontsize=7)
        for k, tower in enumerate(towers):
            axes.plot([k + 0.1, k + 0.9], [-0.05, -0.05], color="0.5", linewidth=1)
            for h, name in enumerate(tower):
                colour = BLOCK_COLOURS[block_number(name) % len(BLOCK_COLOURS)]
                axes.add_patch(
                    Rectangle((k + 0.15, h), 0.7, 0.9, facecolor=colour, edgecolor="0.2", lw=0.5)
                )
                light = sum(colour[:3]) / 3 > 0.5
                axes.text(
                    k + 0.5,
                    h + 0.45,
                    name,
                    ha="center",
                    va="center",
                    fontsize=5,
                    color="black" if light else "white",
                )
    canvas.draw()
    pixels = np.asarray(canvas.buffer_rgba(), dtype=np.uint8)[:, :, :3]
    return np.ascontiguousarray(pixels[:height, :width])


def _strip_towers(towers: object, name: str) -> list[Sequence[str]]:
    """Towers of a strip: lists of block names ``b<n>`` (each drawn in its colour)."""
    from neurovm.blocks.distance import towers_arg
    from neurovm.blocks.vocabulary import block_number as number_of

    checked = towers_arg(towers, name)
    for k, tower in enumerate(checked):
        for b in tower:
            if number_of(b) is None:
                raise ValueError(f"{name}[{k}]: {show(b)} is not a block name (b0, b1, ...)")
    return checked


class MotionRecorder:
    """Captures a frame every ``every`` physics steps of :meth:`World.move_to`.

    Pass it (or its :meth:`on_step`) as the ``on_step`` hook::

        recorder = MotionRecorder(world, start_towers=start, goal_towers=goal)
        recorder.capture()                       # the first frame
        world.move_to(target, on_step=recorder)
        recorder.save("episode.gif")

    With start or goal towers given, every frame carries a strip showing them underneath.
    """

    def __init__(
        self,
        world: World,
        *,
        every: int = 8,
        width: int = 320,
        height: int = 240,
        start_towers: Sequence[Sequence[str]] | None = None,
        goal_towers: Sequence[Sequence[str]] | None = None,
    ) -> None:
        from neurovm.sim.world import World
        from neurovm.trace import checked_count

        if not isinstance(world, World):  # (gym31 G7: refused only at the first frame, by
            raise TypeError(f"world must be a World, got {type(world).__name__}")  # then
        self.world = world  # mid-motion, its physics steps already run)
        self.every = checked_count(every, "every", 1)  # (physics steps per frame)
        self.width, self.height = checked_side(width, "width"), checked_side(height, "height")
        self.frames: list[np.ndarray] = []  # each [height (+ strip), width, 3] uint8
        self._steps = 0
        self._strip = (
            towers_strip(start_towers, goal_towers, width)
            if start_towers is not None or goal_towers is not None
            else None
        )

    def capture(self) -> None:
        """Add a frame of the scene as it is now."""
        frame = render_still(self.world, self.width, self.height)
        if self._strip is not None:
            frame = np.concatenate([frame, self._strip], axis=0)
        self.frames.append(frame)

    def on_step(self, step: int) -> None:
        """The move_to hook: a frame every ``every`` physics steps (counted across motions)."""
        self._steps += 1
        if self._steps % self.every == 0:
            self.capture()

    __call__ = on_step

    @property
    def frame_duration_ms(self) -> float:
        """Real-time playback: ``every`` steps of 1/240 s per frame."""
        return 1000.0 * self.every / 240.0

    def save(self, path: str | os.PathLike[str], *, duration_ms: float | None = None) -> Path:
        """Write the frames as GIF (``.gif``) or MP4 (``.mp4``, needs an mp4 writer), atomically.

        Args:
            path: the file to write; its suffix picks the format.
            duration_ms: per frame; real time (:attr:`frame_duration_ms`) by default.
        """
        from neurovm.atomic import checked_path

        target = Path(checked_path(path))  # (api35 X9: None was pathlib's TypeError)
        if duration_ms is not None and (  # (fuzz24 C4: nan was PIL's error, -5 was written;
                isinstance(duration_ms, bool) or not isinstance(duration_ms, numbers.Real)
                or not math.isfinite(duration_ms) or not 1 <= duration_ms <= 655_350):  # fuzz25
            raise ValueError(f"duration_ms must be a number of milliseconds from 1 to 655350 "
                             f"(a GIF's longest frame), got {duration_ms!r:.40}")  # C2: 1e7)
        if not self.frames:
            raise NeurovmError(f"{target}: nothing recorded yet; pass the recorder to move_to")
        suffix = target.suffix.lower()
        backend = video_backend(target, str(target))
        duration = self.frame_duration_ms if duration_ms is None else float(duration_ms)
        frames = np.stack(self.frames)  # [n, H, W, 3]
        if suffix == ".gif":
            write_image(target, frames, ".gif", duration=duration, loop=0)
            return target
        if backend == "pyav":  # encoded in memory, then written as every result file is
            write_bytes(target, _mp4_bytes(frames, 1000.0 / duration))  # (rec33 X6: a full
            return target  # disk was PyAV's traceback, exit 1)
        with atomic_path(target, suffix=suffix) as temp:
            _write_mp4(temp, frames, 1000.0 / duration, target)
        return target


def write_image(path: str | os.PathLike[str], image: np.ndarray, extension: str,
                **options) -> None:
    """``image`` (a PNG, or GIF frames) encoded in memory by imageio, then written atomically
    as every result file is: a full disk or a read-only folder is one NeurovmError line, and
    no imageio writer is left open for its finalizer to retry (and fail) at exit."""
    import imageio.v3 as iio

    # (fuzz26 A13: a float image was PIL's "Cannot handle this data type")
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or not 2 <= image.ndim <= 4:
        got = (f"{image.dtype} of shape {image.shape}" if isinstance(image, np.ndarray)
               else show(image))
        raise TypeError(f"image must be a uint8 array ([H, W], [H, W, 3|4] or frames), got {got}")
    if extension == ".gif" and image.ndim == 4 and isinstance(options.get("duration"),
                                                             numbers.Real):
        delays = gif_delays(len(image), float(options["duration"]))
        # one frame: PIL's single-image path divides the duration and takes no list
        options["duration"] = delays[0] if len(delays) == 1 else delays
    write_bytes(path, iio.imwrite("<bytes>", image, extension=extension, **options))


def gif_delays(frames: int, duration_ms: float) -> list[int]:
    """Per-frame GIF delays (ms, whole centiseconds, the format's unit) whose running sum
    stays within 5 ms of ``frames`` x ``duration_ms``: rec33 X3, one 33.3 ms delay for all
    was cut to 30 ms (a "real-time" recording played 11 % fast) and 1-9 ms to 0 (shown at
    a viewer's default, often 100 ms). A frame lasts at least 10 ms."""
    ticks = [round(i * duration_ms / 10) for i in range(frames + 1)]
    return [10 * max(1, b - a) for a, b in itertools.pairwise(ticks)]


VIDEO_SUFFIXES = (".gif", ".mp4")


def video_backend(target: Path, where: str) -> str | None:
    """The writer a video ``target`` needs (None for a GIF, imageio's own), or a one-line
    NeurovmError starting ``where`` for another suffix or an MP4 with no writer installed."""
    suffix = target.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise NeurovmError(f"{where}: unknown video format {suffix!r}; use .gif or .mp4")
    if suffix != ".mp4":
        return None
    backend = mp4_backend()
    if backend is None:
        raise NeurovmError(f"{where}: writing .mp4 needs the 'av' or 'imageio-ffmpeg' package; "
                           "install one or save as .gif")
    return backend


def mp4_backend() -> str | None:
    """Which installed package can write MP4: PyAV, imageio-ffmpeg, or none."""
    import importlib.util

    for module, backend in (("av", "pyav"), ("imageio_ffmpeg", "ffmpeg")):
        if importlib.util.find_spec(module) is not None:
            return backend
    return None


def _mp4_bytes(frames: np.ndarray, fps: float) -> bytes:
    """``frames`` as an H.264 MP4 file's bytes (PyAV); an encoder's refusal (libx264 takes
    even sides only) is one ValueError line."""
    import av
    import imageio.v3 as iio

    height, width = frames.shape[1:3]
    if width % 2 or height % 2:  # (rec33 X6: av.error.ExternalError from avcodec_open2)
        raise ValueError(f"an MP4 (H.264) frame needs an even width and height, got "
                         f"{width}x{height} (with the strip): make them even, or save as .gif")
    try:
        return iio.imwrite("<bytes>", frames, extension=".mp4", plugin="pyav",
                           codec="libx264", fps=fps)
    except (av.error.FFmpegError, OSError, RuntimeError, ValueError) as e:
        raise ValueError(f"cannot encode {frames.shape[2]}x{frames.shape[1]} frames as MP4: "
                         f"{str(e).splitlines()[0] if str(e) else type(e).__name__}") from None


def _write_mp4(path: Path, frames: np.ndarray, fps: float, target: Path) -> None:
    import imageio.v2 as iio2

    try:
        iio2.mimwrite(path, list(frames), format="FFMPEG", fps=fps)
    except (OSError, RuntimeError, ValueError) as e:  # (rec33 X6: a full disk, ffmpeg's pipe)
        line = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise NeurovmError(f"{show_path(target)}: cannot write MP4: {line}") from None
