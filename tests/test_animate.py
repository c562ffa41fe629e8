"""``delay-vicsek animate``: movies of bags, decoded again and checked frame by frame.

The leader is drawn as a green disc (render.LEADER_RGB) that no colour map contains; its centroid
in each decoded frame must be an affine image (equal aspect, y up) of the leader's position in the
bag, frame by frame. A leader drawn at the wrong particle, at a stale frame, or with a broken
camera does not fit.
"""
from __future__ import annotations

import os

import numpy as np
import pytest

import msg_tools
from delay_vicsek_ros import make_params
from delay_vicsek_ros.batch import record_run
from delay_vicsek_ros.cli import main
from delay_vicsek_ros.viz.animate import AnimateOptions, animate
from delay_vicsek_ros.viz.movie import MovieWriter, read_movie
from delay_vicsek_ros.viz.render import LEADER_RGB


def green_mask(frames: np.ndarray) -> np.ndarray:
    f = frames.astype(np.int16)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    return (g > LEADER_RGB[1] - 55) & (r < 80) & (b < 80)


def centroids(frames: np.ndarray) -> np.ndarray:
    """(T, 2) centroid (column, row) of the green pixels of each frame; NaN if none."""
    out = np.full((len(frames), 2), np.nan)
    for k, m in enumerate(green_mask(frames)):
        rows, cols = np.nonzero(m)
        if len(rows) >= 8:
            out[k] = cols.mean(), rows.mean()
    return out


def fit_equal_aspect(xy: np.ndarray, px: np.ndarray) -> tuple[float, float]:
    """Least-squares col = a x + b, row = −a y + c; returns (a, max residual in px)."""
    n = len(xy)
    A = np.zeros((2 * n, 3))
    rhs = np.empty(2 * n)
    A[:n, 0], A[:n, 1], rhs[:n] = xy[:, 0], 1.0, px[:, 0]
    A[n:, 0], A[n:, 2], rhs[n:] = -xy[:, 1], 1.0, px[:, 1]
    sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    return float(sol[0]), float(np.abs(A @ sol - rhs).max())


@pytest.fixture(scope="module")
def periodic_bag(tmp_path_factory):
    """A kicked leader crossing a small periodic box several times (N = 40, 80 steps)."""
    p = make_params(n_particles=40, boundary="periodic", box_size=6.0, init="uniform",
                    initial_headings="random", speed=0.5, noise=0.1, delay=1,
                    leader_rule="kick", leader_position="random", turn_angle=1.0, steps=80,
                    seed=4)
    path = tmp_path_factory.mktemp("bags") / "kick_periodic"
    res = record_run(p, path)
    return path, p, res.leaders


def test_mp4_frames_show_the_leader_where_the_bag_has_it(periodic_bag, tmp_path):
    bag, p, leaders = periodic_bag
    out = tmp_path / "flock.mp4"
    res = animate(bag, out, AnimateOptions(size=(4.0, 3.0), dpi=80, stride=2, trail=10))
    frames, fps = read_movie(out)
    assert res.frames == len(frames) == 41  # steps 0, 2, ..., 80
    assert list(res.steps) == list(range(0, 81, 2))
    assert frames.shape[1:] == (240, 320, 3) and (res.width, res.height) == (320, 240)
    assert fps == pytest.approx(30.0)
    # not blank: every frame has content, and the flock moves from frame to frame
    assert (frames.reshape(len(frames), -1).std(axis=1) > 20).all()
    moved = np.abs(np.diff(frames.astype(np.int16), axis=0)).reshape(len(frames) - 1, -1)
    assert (moved.max(axis=1) > 100).all()
    series = msg_tools.read_pose_frames(bag)
    leader_xy = series.positions[::2, int(leaders[0])]
    found = centroids(frames)
    assert np.isfinite(found).all(), "a frame without the leader marker"
    scale, residual = fit_equal_aspect(leader_xy, found)
    # the box (L = 6 plus 2 % margins) fills the panel's height (84 % of 240 px)
    assert scale == pytest.approx(0.84 * 240 / (6.0 * 1.04), rel=0.15)
    assert residual < 2.0, f"leader marker off its bag position by {residual:.1f} px"


def test_gif_rate_colour_window_and_comoving_camera(tmp_path):
    p = make_params(n_particles=20, flock_diameter=4.0, speed=0.5, noise=0.05, delay=2,
                    leader_rule="turn", turn_angle=0.05, steps=40, seed=1)
    bag = tmp_path / "turn"
    res0 = record_run(p, bag)
    out = tmp_path / "turn.gif"
    res = animate(bag, out, AnimateOptions(color="rate", glyph="dot", window=(10, 30),
                                           size=(4.0, 3.0), dpi=80, fps=10))
    frames, fps = read_movie(out)
    assert res.frames == len(frames) == 21 and list(res.steps) == list(range(10, 31))
    assert frames.shape[1:] == (240, 320, 3)
    series = msg_tools.read_pose_frames(bag)
    pos = series.positions[10:31]
    # the camera follows the centre of mass: the leader relative to it is what is drawn
    rel = pos[:, int(res0.leaders[0])] - pos.mean(axis=1)
    found = centroids(frames)
    assert np.isfinite(found).all()
    scale, residual = fit_equal_aspect(rel, found)
    assert scale > 0 and residual < 2.0
    # the turning leader is the fastest turner: coloured, not grey, under --color rate
    assert np.abs(frames.astype(int)[..., 0] - frames.astype(int)[..., 2]).max() > 60


def _cli(*argv):
    return main(["animate", *map(str, argv)])


def test_bad_input_one_line_exit_2_and_no_partial_file(periodic_bag, tmp_path, capsys):
    bag, _, _ = periodic_bag
    cases = [
        ((bag, "--out", tmp_path / "x.avi"), "unknown movie format '.avi'"),
        ((bag, "--out", tmp_path / "missing" / "x.mp4"), "does not exist"),
        ((tmp_path / "nobag", "--out", tmp_path / "x.mp4"), "no bag at"),
        ((bag, "--out", tmp_path / "x.mp4", "--fps", "0"), "--fps = 0.0 is out of range"),
        ((bag, "--out", tmp_path / "x.mp4", "--follow", "40"), "valid range [0, 39]"),
        ((bag, "--out", tmp_path / "x.mp4", "--window", "90:"), "no frame in --window"),
        ((bag, "--out", tmp_path / "x.mp4", "--camera", "flock"), "only 'box'"),
        ((bag, "--out", tmp_path / "x.mp4", "--size", "0x3"), "--size = '0x3'"),
    ]
    bad = tmp_path / "badbag"
    bad.mkdir()
    (bad / "metadata.yaml").write_text("not: a bag\n")
    cases.append(((bad, "--out", tmp_path / "x.mp4"), "rosbag2_bagfile_information"))
    for argv, message in cases:
        assert _cli(*argv, "--quiet") == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, (argv, err)
        assert "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == ["badbag"]  # nothing written, no .part file
    # an existing movie is kept without --force
    keep = tmp_path / "keep.mp4"
    keep.write_bytes(b"old")
    assert _cli(bag, "--out", keep, "--quiet") == 2
    assert "exists; use --force" in capsys.readouterr().err and keep.read_bytes() == b"old"


def test_interrupted_render_leaves_nothing(periodic_bag, tmp_path):
    bag, _, _ = periodic_bag

    def stop(phase, done, total):
        if phase == "draw" and done == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        animate(bag, tmp_path / "cut.webm", AnimateOptions(size=(4.0, 3.0), dpi=80),
                progress=stop)
    assert os.listdir(tmp_path) == []


def test_movie_writer_round_trip_all_formats(tmp_path):
    """A green square moving right: each format keeps the frame count and where it is."""
    for suffix in (".mp4", ".webm", ".gif"):
        path = tmp_path / f"m{suffix}"
        with MovieWriter(path, 64, 48, 10) as w:  # GIF delays are in 1/100 s
            for k in range(10):
                a = np.full((48, 64, 3), 255, np.uint8)
                a[16:32, 4 * k:4 * k + 16] = LEADER_RGB
                w.write(a)
        frames, fps = read_movie(path)
        assert frames.shape == (10, 48, 64, 3) and fps == pytest.approx(10.0)
        cols = centroids(frames)[:, 0]
        assert np.allclose(cols, 4 * np.arange(10) + 7.5, atol=1.0), (suffix, cols)


def test_figure_movie_and_reproduce_movies_flag(tmp_path, monkeypatch, capsys):
    """``reproduce FIGURE --movies`` writes FIGURE.mp4 next to the figure: the scenario's bag,
    drawn (small spec here; the real ones differ only in size)."""
    import importlib

    from delay_vicsek_ros.viz import figure_movies

    reproduce_module = importlib.import_module("delay_vicsek_ros.experiments.reproduce")

    small = figure_movies.MovieSpec("sudden_turn", {"delay": 2, "steps": 24, "seed": 0},
                                    {"size": (4.0, 3.0), "dpi": 80, "stride": 2}, "test")
    monkeypatch.setitem(figure_movies.MOVIES, "polarizationvarytau", small)
    path = figure_movies.figure_movie("polarizationvarytau", str(tmp_path / "figs"), log=None)
    assert path == str(tmp_path / "figs" / "polarizationvarytau.mp4")
    frames, _ = read_movie(path)
    assert frames.shape == (13, 240, 320, 3) and np.isfinite(centroids(frames)).all()

    calls = []
    monkeypatch.setattr(figure_movies, "figure_movie", lambda label, out: calls.append(
        (label, out)))
    monkeypatch.setattr(reproduce_module, "reproduce", lambda *a, **k: [])
    out = str(tmp_path / "o")
    assert main(["reproduce", "all", "--movies", "--out", out, "--no-cache", "--quiet"]) == 0
    assert calls == [(x, out) for x in ("trajectories", "polarizationvarytau",
                                        "SpatialSignalSpreading2", "SpatialSignalSpreading1")]
    calls.clear()
    assert main(["reproduce", "LinearResp", "--movies", "--out", out, "--no-cache",
                 "--quiet"]) == 0
    assert calls == [] and "no movie for LinearResp" in capsys.readouterr().out
    assert main(["reproduce", "LinearResp", "--out", out, "--no-cache", "--quiet"]) == 0
    assert calls == []
