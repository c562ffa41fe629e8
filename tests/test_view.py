"""``delay-vicsek view --headless``: a live simulator process over real DDS on loopback, drawn into
a movie whose frames are checked (count, size, non-blank, the leader where the batch run of the
same seed has it; the live frames are bit for bit the batch run's).

The simulator's topics are remapped into ``/flockA`` (today its names are absolute; once they are
relative, ``-r __ns:=/flockA`` does the same); a second viewer in ``/other`` must see nothing.
"""
from __future__ import annotations

import sys

import numpy as np
import pytest
import yaml

from delay_vicsek_ros import Simulation, make_params
from delay_vicsek_ros.viz.movie import read_movie

from test_animate import centroids, fit_equal_aspect

SCENARIO = dict(n_particles=40, boundary="periodic", box_size=6.0, init="uniform",
                initial_headings="random", speed=0.5, noise=0.1, delay=1, leader_rule="kick",
                leader_position="random", turn_angle=1.0, steps=120, seed=4)


def _viewer(procs, name, *args):
    main = "import sys; from delay_vicsek_ros.cli import main; sys.exit(main(sys.argv[1:]))"
    return procs.start(name, [sys.executable, "-c", main, "view", "--headless", "--size", "4x3",
                              "--dpi", "80", *map(str, args)])


def test_view_headless_movie_of_a_live_simulator(ros_procs, tmp_path):
    params_file = tmp_path / "scenario.yaml"
    params_file.write_text(yaml.safe_dump({"/**": {"ros__parameters": SCENARIO}}))
    node_file = tmp_path / "simulator.yaml"
    node_file.write_text(yaml.safe_dump({"/simulator": {"ros__parameters": {
        "min_subscribers": 1, "rate_hz": 60.0, "schedule_scenario": True}}}))
    out = tmp_path / "live.mp4"
    _viewer(ros_procs, "viewer", "--namespace", "/flockA", "--out", out, "--timeout", "60",
            "--trail", "5")
    _viewer(ros_procs, "stranger", "--namespace", "/other", "--out", tmp_path / "none.mp4",
            "--timeout", "6")
    remaps = []
    for topic in ("/flock/poses", "/flock/provenance", "/flock/status"):
        remaps += ["-r", f"{topic}:=/flockA{topic}"]
    ros_procs.node("simulator", "--params-file", str(params_file), "--params-file",
                   str(node_file), *remaps)
    assert ros_procs.wait("viewer", 90) == 0, ros_procs.log("viewer")[-3000:] + \
        ros_procs.log("simulator")[-2000:]
    log = ros_procs.log("viewer")
    assert "stopped: finished" in log, log[-2000:]
    assert ros_procs.wait("stranger", 60) == 2
    stranger = ros_procs.log("stranger")
    assert "no frame on /other/flock/poses within 6 s" in stranger, stranger[-2000:]
    assert not (tmp_path / "none.mp4").exists()

    frames, fps = read_movie(out)
    assert frames.shape == (SCENARIO["steps"] + 1, 240, 320, 3), frames.shape
    assert fps == pytest.approx(30.0)
    assert (frames.reshape(len(frames), -1).std(axis=1) > 20).all()
    # the same seed without ROS: the leader's track the movie must show
    p = make_params(SCENARIO)
    sim = Simulation(p)
    leader = int(sim.leaders[0])
    track = np.array([pos[leader].copy() for _, pos, _ in sim.iterate(p.steps, 1)])
    found = centroids(frames)
    assert np.isfinite(found).all(), "a frame without the leader marker"
    scale, residual = fit_equal_aspect(track, found)
    assert scale == pytest.approx(0.84 * 240 / (6.0 * 1.04), rel=0.15)
    assert residual < 2.0, f"leader marker off the batch run's position by {residual:.1f} px"


def test_view_bad_options_one_line_exit_2(tmp_path, capsys):
    from delay_vicsek_ros.cli import main

    for argv, message in [
        (["view", "--headless"], "--headless needs --out"),
        (["view", "--headless", "--out", str(tmp_path / "x.avi")], "unknown movie format"),
        (["view", "--headless", "--out", str(tmp_path / "x.mp4"), "--frames", "-3"],
         "--frames = '-3' is out of range"),
        (["view", "--headless", "--out", str(tmp_path / "x.mp4"), "--timeout", "0"],
         "--timeout = '0' is out of range"),
    ]:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, (argv, err)
