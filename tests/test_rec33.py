"""rec33: the media outputs (render's PNG still, solve/demo --record's GIF) as files on disk."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from clihelp import assert_one_line_error

SMALL = {"bases": 2, "start": [["b0"], []], "goal": [[], ["b0"]]}


def neurovm(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "neurovm.cli", *args], check=False,
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def one_error_line(p: subprocess.CompletedProcess) -> str:
    return assert_one_line_error(p.returncode, p.stderr)


@pytest.fixture
def small_problem(tmp_path: Path) -> Path:
    f = tmp_path / "p.json"
    f.write_text(json.dumps(SMALL))
    return f


# ------------------------------------------------------------------ X1: FIFOs and devices


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_x1_render_out_fifo_refused_and_kept(small_problem: Path, tmp_path: Path) -> None:
    """rec33 X1: a FIFO (or a link to one) as render's --out was replaced by a PNG file."""
    fifo = tmp_path / "still.png"
    os.mkfifo(fifo)
    link = tmp_path / "link.png"
    link.symlink_to(fifo)
    for out in (fifo, link):
        line = one_error_line(neurovm("render", str(small_problem), "--out", str(out),
                                      "--width", "64", "--height", "48"))
        assert "not a regular file" in line and out.name in line
    assert fifo.is_fifo() and link.is_symlink() and link.is_fifo()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_x1_record_fifo_refused_before_the_episode(small_problem: Path, tmp_path: Path) -> None:
    fifo = tmp_path / "ep.gif"
    os.mkfifo(fifo)
    p = neurovm("solve", str(small_problem), "--sim", "pybullet", "--record", str(fifo))
    line = one_error_line(p)
    assert "--record" in line and "not a regular file" in line
    assert "final" not in p.stdout + p.stderr  # refused before the episode
    assert fifo.is_fifo()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_x1_python_writers_refuse_a_fifo(tmp_path: Path) -> None:
    from neurovm.atomic import write_bytes
    from neurovm.errors import NeurovmError
    from neurovm.sim.render import write_image

    fifo = tmp_path / "x.png"
    os.mkfifo(fifo)
    with pytest.raises(NeurovmError, match="not a regular file"):
        write_image(fifo, np.zeros((4, 4, 3), np.uint8), ".png")
    with pytest.raises(NeurovmError, match="not a regular file"):
        write_bytes(fifo, b"data")
    assert fifo.is_fifo()
    assert not [f for f in os.listdir(tmp_path) if f != "x.png"]  # no temporary left


# ------------------------------------------------------------------ X5: an unwritable target


@pytest.fixture
def locked_file(tmp_path: Path):
    """A file this user cannot replace: immutable (root, chattr) or read-only (others)."""
    f = tmp_path / "locked.gif"
    f.write_bytes(b"old bytes")
    if os.geteuid() == 0:
        if subprocess.run(["chattr", "+i", str(f)], capture_output=True, check=False).returncode:
            pytest.skip("root without chattr +i: every file is writable")
        yield f
        subprocess.run(["chattr", "-i", str(f)], capture_output=True, check=False)
    else:
        f.chmod(0o444)
        yield f


def test_x5_unwritable_record_refused_before_the_episode(small_problem: Path,
                                                         locked_file: Path) -> None:
    """rec33 X5: the episode ran, then 'cannot write' (the work lost): check_out_file did not
    try the existing file as the run folders' checks do."""
    p = neurovm("solve", str(small_problem), "--sim", "pybullet", "--record", str(locked_file))
    line = one_error_line(p)
    assert line.startswith("neurovm: error: --record") and "cannot write" in line
    assert "another --record" in line and "final" not in p.stdout + p.stderr
    assert locked_file.read_bytes() == b"old bytes"


def test_x5_unwritable_still_refused_before_rendering(small_problem: Path,
                                                      locked_file: Path) -> None:
    from neurovm.errors import NeurovmError
    from neurovm.out_paths import check_out_file

    with pytest.raises(NeurovmError, match="--out .*cannot write"):
        check_out_file(locked_file, (".gif",))


# ------------------------------------------------- X2, X3, X4: one recorded episode, read back

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "example.json"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[dict, Path]:
    """docs/example.json solved in PyBullet and recorded (1,794 physics steps: not a multiple
    of the recorder's 8)."""
    folder = tmp_path_factory.mktemp("rec33")
    gif = folder / "episode.gif"
    p = neurovm("solve", str(EXAMPLE), "--sim", "pybullet", "--record", str(gif), "--json")
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout), gif


def _delays(gif: Path) -> list[int]:
    from PIL import Image

    with Image.open(gif) as im:
        out = []
        for i in range(im.n_frames):
            im.seek(i)
            out.append(im.info["duration"])
        return out


def test_x2_json_names_the_recording(recorded) -> None:
    """rec33 X2: solve --json (and demo --json) did not name the file it had written."""
    out, gif = recorded
    assert out["record"] == str(gif) and gif.is_file()


def test_x2_json_record_is_null_without_one(small_problem: Path) -> None:
    p = neurovm("solve", str(small_problem), "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["record"] is None


def test_x3_gif_plays_in_real_time(recorded) -> None:
    """rec33 X3: every 33.3 ms frame (8 steps of 1/240 s) was written as 30 ms."""
    _, gif = recorded
    delays = _delays(gif)
    assert set(delays) <= {30, 40}
    assert abs(sum(delays) - len(delays) * 8000 / 240) <= 10


def test_x3_short_durations_are_not_zero(tmp_path: Path) -> None:
    from neurovm.sim.render import gif_delays, write_image

    frames = np.zeros((5, 8, 8, 3), np.uint8)
    frames[:, 0, 0, 0] = np.arange(5) * 50  # frames that differ: none is merged
    write_image(tmp_path / "f.gif", frames, ".gif", duration=5, loop=0)
    assert _delays(tmp_path / "f.gif") == [10] * 5
    assert set(gif_delays(6, 25.0)) == {20, 30} and sum(gif_delays(6, 25.0)) == 150
    assert sum(gif_delays(300, 1000 * 6 / 240)) == 7500


@pytest.mark.parametrize("duration", [5, 40, 33.3])
def test_x3_one_frame_gif(tmp_path: Path, duration: float) -> None:
    """rec33 X3 on landing: the per-frame delays went to PIL as a list, which its one-frame
    path divides by 10 (a TypeError for a recording of one frame)."""
    from neurovm.sim.render import write_image

    write_image(tmp_path / "one.gif", np.zeros((1, 8, 8, 3), np.uint8), ".gif",
                duration=duration, loop=0)
    assert _delays(tmp_path / "one.gif") == [max(10, 10 * round(duration / 10))]


def test_x4_last_frame_is_the_end_of_the_episode(recorded) -> None:
    """rec33 X4: frames every 8 steps only: the last was 2 steps before the episode's end."""
    out, gif = recorded
    steps = out["physics_steps"]
    assert steps % 8, "the example no longer tests a partial last frame"
    assert len(_delays(gif)) == 1 + -(-steps // 8)


def test_x2_demo_json_names_no_recording() -> None:
    p = neurovm("demo", "--blocks", "2", "--bases", "2", "--sim", "none", "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["record"] is None


# ------------------------------------------------------------------ X6: MP4 (PyAV) failures

FULL_DISK = """
import resource, signal, sys
import numpy as np
from neurovm.errors import NeurovmError
from neurovm.sim.render import MotionRecorder

signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit: EFBIG, as ENOSPC
rec = MotionRecorder.__new__(MotionRecorder)
rec.every = 8
rec.frames = list((np.random.default_rng(0).random((12, 64, 64, 3)) * 255).astype(np.uint8))
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
try:
    rec.save(sys.argv[1])
except NeurovmError as e:
    print("NeurovmError:", e)
"""


def _fake_recorder(width: int, height: int):
    from neurovm.sim.render import MotionRecorder

    rec = MotionRecorder.__new__(MotionRecorder)  # frames of its own, no World needed
    rec.every = 8
    rec.frames = [np.full((height, width, 3), 40 * i, np.uint8) for i in range(4)]
    return rec


def test_x6_mp4_on_a_full_disk_is_one_line_and_keeps_the_old_file(tmp_path: Path) -> None:
    """rec33 X6: PyAV wrote the temporary file itself; a full disk was its traceback
    (PyAVCallbackError, then an EOFError from a finalizer), exit 1."""
    pytest.importorskip("av")
    resource = pytest.importorskip("resource")
    assert resource
    old = tmp_path / "old.mp4"
    old.write_bytes(b"old bytes")
    p = subprocess.run([sys.executable, "-c", FULL_DISK, str(old)], capture_output=True,
                       text=True, check=False, timeout=120)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    assert p.stdout.startswith("NeurovmError:") and "cannot write" in p.stdout
    assert old.read_bytes() == b"old bytes" and os.listdir(tmp_path) == ["old.mp4"]


def test_x6_mp4_odd_sides_are_a_value_error(tmp_path: Path) -> None:
    pytest.importorskip("av")
    with pytest.raises(ValueError, match="even width and height, got 65x49"):
        _fake_recorder(65, 49).save(tmp_path / "odd.mp4")
    assert not os.listdir(tmp_path)
    out = _fake_recorder(64, 48).save(tmp_path / "even.mp4")
    import imageio.v3 as iio

    assert iio.imread(out, plugin="pyav").shape == (4, 48, 64, 3)


# ------------------------------------------------- X7: the Python API's record, checked first


@pytest.mark.parametrize("name", ["x.png", "no-such-folder/x.gif", "x"])
def test_x7_solve_checks_record_before_the_episode(tmp_path: Path, name: str,
                                                  monkeypatch) -> None:
    """rec33 X7: solve(record=...) ran the whole episode before the path was refused."""
    from neurovm.blocks.problem import Problem
    from neurovm.episode import solve
    from neurovm.errors import NeurovmError

    where = sys.modules["neurovm.episode.solve"]  # (the package's solve is the function)
    ran: list[int] = []
    monkeypatch.setattr(where, "machine_commands", lambda *a, **k: ran.append(1) or 1 / 0)
    with pytest.raises(NeurovmError, match="record"):
        solve(Problem.from_json(SMALL), "rvm", "pybullet", record=str(tmp_path / name))
    assert not ran


# ------------------------------------------------------------------ X8: a loop of links


def test_x8_a_loop_of_links_is_refused_before_the_episode(small_problem: Path,
                                                          tmp_path: Path) -> None:
    """rec33 X8: --record over a link to itself ran the episode, then replaced the link with
    a file (a link is written through to the file it names: a loop names none)."""
    loop = tmp_path / "loop.gif"
    loop.symlink_to(loop.name)
    p = neurovm("solve", str(small_problem), "--sim", "pybullet", "--record", str(loop))
    line = one_error_line(p)
    assert "--record" in line and "symbolic links" in line
    assert "final" not in p.stdout + p.stderr
    assert loop.is_symlink() and os.readlink(loop) == loop.name
