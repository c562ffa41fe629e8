"""Hostile but fair use of `delay-vicsek run` and `analyze`: signals, memory, config
files, output paths and bags that lie each end in one line (exit 2) or a clean bag."""
from __future__ import annotations

import json
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader as RosbagsReader

import msg_tools
from delay_vicsek_ros import load_config, make_params
from delay_vicsek_ros.batch import PROVENANCE_KEY, record_run
from delay_vicsek_ros.cli import main
from delay_vicsek_ros.engine import Simulation, memory
from delay_vicsek_ros.engine.workspace import make_workspace
from delay_vicsek_ros.params import ParameterError
from conftest import terminal_signals

ROOT = Path(__file__).resolve().parent.parent


def _start_run(out: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "delay_vicsek_ros.cli", "run", *args,
                             "--out", str(out), "--quiet", "--no-plot"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=terminal_signals)


def _wait_for_bytes(proc: subprocess.Popen, file: Path, size: int, timeout: float = 120) -> None:
    t0 = time.monotonic()
    while not (file.exists() and file.stat().st_size >= size):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, f"{file} did not reach {size} bytes"
        time.sleep(0.005)


def _every_reader(bag: Path) -> dict:
    """Message counts of metadata.yaml, BagReader, rosbags and the mcap library (summary and
    index)."""
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(bag / f"{bag.name}_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        stats = reader.get_summary().statistics.message_count
        indexed = sum(1 for _ in reader.iter_messages())
    with RosbagsReader(bag) as rr:
        rosbags = sum(1 for _ in rr.messages())
    return {"metadata": meta["message_count"], "mcap statistics": stats, "mcap indexed": indexed,
            "rosbags": rosbags, "BagReader": sum(msg_tools.BagReader(bag).check_counts().values())}


# ------------------------------------------------------------------------------ signals
def test_sigint_and_sigterm_at_random_moments_leave_bags_every_reader_agrees_on(tmp_path):
    """N = 2·10⁴: every frame (1.1 MB) ends an MCAP chunk, so the signals land in and around
    chunk writes; N = 2000: a chunk every 9 frames. Before: 4 of 10 Ctrl-C left a summary counting one
    chunk more than the index (rosbags read fewer messages or crashed), and SIGTERM left no
    metadata.yaml."""
    rng = random.Random(9)
    for k, (sig, n, steps) in enumerate(((signal.SIGINT, 20000, 300),
                                         (signal.SIGTERM, 20000, 300),
                                         (signal.SIGINT, 2000, 20000))):
        out = tmp_path / f"bag{k}"
        proc = _start_run(out, "linear_response", "--set", f"n_particles={n}", "--steps",
                          str(steps), "--set", "leader_start=0")
        _wait_for_bytes(proc, out / f"bag{k}_0.mcap", 3_000_000)
        time.sleep(rng.uniform(0.0, 0.4))
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 128 + sig, stderr
        assert "Traceback" not in stderr and "the bag holds every frame" in stderr
        counts = _every_reader(out)
        assert len(set(counts.values())) == 1 and counts["metadata"] > 2, counts
        prov = json.loads(msg_tools.BagReader(out).custom_data[PROVENANCE_KEY])
        assert prov["interrupted_at_step"] >= counts["metadata"] - 2
        assert prov.get("interrupted_by", "SIGINT") == signal.Signals(sig).name


@pytest.mark.parametrize("after", [0.3, 0.8, 1.5])
def test_ctrl_c_while_the_command_starts_is_one_line_and_130(tmp_path, after):
    """Ctrl-C while the package's modules load (numba, the parts: a second or two), while the
    config is read or once the run has begun: always one line and exit status 130."""
    proc = _start_run(tmp_path / "bag", "sudden_turn", "--set", "steps=200000")
    time.sleep(after)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    # 130, or killed by SIGINT (-2), which a shell reports as 130 too: when the signal lands
    # while the modules load, the interpreter sometimes ends the process by SIGINT after the
    # command has caught the interrupt and printed its line (cause not found)
    assert proc.returncode in (130, -signal.SIGINT), (proc.returncode, err)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1].startswith(("delay-vicsek: interrupted", "interrupted")), err


def test_ctrl_c_during_one_long_kernel_call_stops_the_run_at_once(tmp_path):
    """5·10⁵ particles in a disc of diameter 6 all see each other: one step is ~10¹¹ pair
    tests (≥ 12 s). Before, Ctrl-C waited for the step to end (N = 10⁷ ignored it for 500 s);
    now the kernel runs without the GIL in a worker thread and the run stops at once with the
    frames recorded so far."""
    warm = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", "run", "sudden_turn",
                           "--steps", "2", "--out", str(tmp_path / "warm"), "--quiet",
                           "--no-plot"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert warm.returncode == 0, warm.stderr          # the kernel is compiled and cached
    out = tmp_path / "dense"
    proc = _start_run(out, "sudden_turn", "--set", "n_particles=500000", "--steps", "3")
    _wait_for_bytes(proc, out / "dense_0.mcap", 500_000 * 56)       # frame 0 is written
    time.sleep(2.0)                                                  # inside step 0 -> 1
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=300)
    waited = time.monotonic() - t0
    assert proc.returncode == 130, stderr
    assert waited < 5.0, f"the run took {waited:.1f} s to stop"
    assert _every_reader(out)["metadata"] == 2            # provenance + frame 0
    prov = json.loads(msg_tools.BagReader(out).custom_data[PROVENANCE_KEY])
    assert prov["interrupted_at_step"] == 0


# ------------------------------------------------------------------------------ memory
def test_memory_estimate_matches_the_arrays_the_engine_allocates():
    for n, delay in ((30, 0), (1000, 7), (5000, 2)):
        p = make_params(n_particles=n, delay=delay)
        sim = Simulation(p)
        est = memory.estimate_run_memory(p)
        ring = sim.state.positions_history.nbytes + sim.state.headings_history.nbytes
        assert est.history == ring == 32 * (delay + 1) * n
        cap = max(4 * n, 64)
        assert memory.workspace_bytes(n, cap) == sum(a.nbytes for a in make_workspace(n, cap)
                                                      if isinstance(a, np.ndarray))
        assert est.frames == 4 * 56 * n


def test_memory_estimate_bounds_the_measured_peak(tmp_path):
    """A batch run's resident peak lies below the estimate and above half of it. The peak is
    the process's own VmHWM: ``ru_maxrss`` keeps, across fork and exec, the resident size of
    the parent it was forked from (here pytest, ~700 MB late in the suite)."""
    code = ("import sys; from delay_vicsek_ros import load_config; "
            "from delay_vicsek_ros.batch import record_run; "
            "from delay_vicsek_ros.engine.memory import estimate_run_memory; "
            "p = load_config('linear_response', {'n_particles': 200000, 'delay': 30, "
            "'steps': 3, 'leader_start': 0}); record_run(p, sys.argv[1]); "
            "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')]; "
            "print(int(hwm[0].split()[1]) * 1024, estimate_run_memory(p).total)")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "bag")], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    peak, estimate = map(int, proc.stdout.split())
    assert 0.5 * estimate < peak < estimate, (peak, estimate)


def test_a_run_that_cannot_fit_is_refused_in_one_line_before_anything_exists(tmp_path,
                                                                             monkeypatch):
    out = tmp_path / "huge"
    proc = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", "run", "sudden_turn",
                           "--set", "n_particles=1000000", "--set", "delay=100000", "--out",
                           str(out), "--quiet"], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1
    assert "not enough memory for N = 1000000, delay = 100000" in proc.stderr
    assert "TiB" in proc.stderr and "available" in proc.stderr
    assert not out.exists()
    # the batch API refuses too, from the machine's available memory
    monkeypatch.setattr(memory, "available_memory", lambda: 50 * 2**20)
    p = load_config("sudden_turn", {"n_particles": 100000, "steps": 2})
    with pytest.raises(memory.InsufficientMemory, match=r"needs .* the machine has 50.00 MiB"):
        record_run(p, out)
    assert not out.exists()
    with pytest.raises(memory.InsufficientMemory, match="2 runs at once"):
        memory.check_run_memory(p, copies=2, available=memory.estimate_run_memory(p).total + 1)


# ------------------------------------------------------------------------------ config files
def _run_main(capsys, *args) -> tuple[int, str]:
    rc = main(["run", *args, "--quiet", "--no-plot"])
    return rc, capsys.readouterr().err


@pytest.mark.parametrize("text, message", [
    ("delay: 010\n", "'010' is read by YAML 1.1 as an octal number (leading zero), = 8; write "
                     "plain decimal digits, e.g. 10 (or 8); quote it"),
    ("steps: 1:30\n", "'1:30' is read by YAML 1.1 as a base-60 (sexagesimal) number, = 90"),
    ("delay: 0x10\n", "= 16; write plain decimal digits, e.g. 16"),
    ("steps: 1_000\n", "digit separators, = 1000"),
    ("frame_id: on\n", "'on' is read by YAML 1.1 as True; quote it ('on') for a string"),
    ("delay: 1\nnoise: 0.1\ndelay: 2\n", "line 3: key 'delay' appears twice (lines 1 and 3)"),
    ("/**:\n  ros__parameters:\n    delay: 1\n    delay: 2\n", "key 'delay' appears twice"),
])
def test_yaml_surprises_in_a_config_file_are_refused(tmp_path, capsys, text, message):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(text)
    rc, err = _run_main(capsys, str(cfg), "--out", str(tmp_path / "o"))
    assert rc == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, message", [
    (["--set", "delay=010"], "override 'delay=010': '010' is read by YAML 1.1 as an octal"),
    (["--set", "delay=0x10"], "override 'delay=0x10': '0x10' is read by YAML 1.1"),
    (["--set", "steps=1:30"], "= 90; write plain decimal digits, e.g. 90"),
    (["--seed", "1", "--set", "seed=2"], "parameter 'seed' is given twice (--seed 1 and --set "
                                         "seed=2); give it once"),
    (["--set", "delay=1", "--set", "delay=2"], "'delay' is given twice (--set delay=1 and --set "
                                               "delay=2)"),
    (["--steps", "5", "--set", "steps=6"], "'steps' is given twice"),
])
def test_ambiguous_or_conflicting_overrides_are_refused(tmp_path, capsys, args, message):
    rc, err = _run_main(capsys, "sudden_turn", "--out", str(tmp_path / "o"), *args)
    assert rc == 2 and message in err and err.count("\n") == 1, err


def test_scientific_notation_is_a_number_and_plain_forms_still_work(tmp_path):
    """YAML 1.1 (PyYAML) leaves 5e-5 and 1.0e3 as strings, so `--set turn_angle=5e-5` was
    refused as "not a number"; they are read as numbers now, in files and overrides."""
    from delay_vicsek_ros.params import parse_override

    assert parse_override("turn_angle=5e-5") == ("turn_angle", 5e-5)
    assert parse_override("time_step=1.0e3") == ("time_step", 1000.0)
    assert parse_override("delay=1E1") == ("delay", 10.0)
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("leader_rule: turn\nturn_angle: -2e-4\ndelay: 10\n")
    p = load_config(cfg)
    assert (p.turn_angle, p.delay) == (-2e-4, 10)
    assert parse_override("seed=0") == ("seed", 0)
    assert parse_override("frame_id=010") == ("frame_id", "010")     # a string field
    assert parse_override("noise=-0.5") == ("noise", -0.5)


def test_huge_and_binary_config_files_are_one_line_errors(tmp_path, capsys):
    big = tmp_path / "big.yaml"
    big.write_text("delay: 1\n" + "# padding\n" * 200_000)           # 2 MB of valid YAML
    rc, err = _run_main(capsys, str(big), "--out", str(tmp_path / "o"))
    assert rc == 2 and "is larger than 1048576 bytes" in err, err
    binary = tmp_path / "latin1.yaml"
    binary.write_bytes("frame_id: caf\xe9\n".encode("latin-1"))
    rc, err = _run_main(capsys, str(binary), "--out", str(tmp_path / "o"))
    assert rc == 2 and "is not UTF-8 text: byte 0xe9 at offset 13" in err, err
    with pytest.raises(ParameterError, match="larger than"):        # a device is capped too
        load_config("/dev/zero")


# ------------------------------------------------------------------------------ output paths
def test_plot_into_an_unwritable_place_says_the_bag_is_fine(tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("a file, not a directory")
    out = tmp_path / "bag"
    rc = main(["run", "sudden_turn", "--steps", "6", "--out", str(out), "--quiet", "--plot",
               str(blocker / "plot.png")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert f"cannot write the plot {blocker / 'plot.png'}" in err
    assert f"the bag {out} is complete and fine (7 frames on /flock/poses)" in err
    assert msg_tools.BagReader(out).check_counts()["/flock/poses"] == 7
    # an image format matplotlib cannot write is refused before the run
    rc = main(["run", "sudden_turn", "--steps", "6", "--out", str(tmp_path / "b2"), "--quiet",
               "--plot", str(tmp_path / "plot.xyz")])
    err = capsys.readouterr().err
    assert rc == 2 and "'xyz' is not an image format matplotlib writes" in err, err
    assert not (tmp_path / "b2").exists()


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bags") / "kick"
    record_run(load_config("sudden_turn", {"steps": 40, "delay": 1}), out)
    return out


def _copy_bag(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.iterdir():
        name = f.name.replace(src.name, dst.name)
        (dst / name).write_bytes(f.read_bytes())
    meta = dst / "metadata.yaml"
    meta.write_text(meta.read_text().replace(src.name + "_0.mcap", dst.name + "_0.mcap"))
    return dst


def _analyze(capsys, *args) -> tuple[int, str]:
    rc = main(["analyze", *map(str, args)])
    return rc, capsys.readouterr().err


def test_analyze_out_onto_an_existing_file(tmp_path, capsys, small_bag):
    target = tmp_path / "analysis.txt"
    target.write_text("x")
    rc, err = _analyze(capsys, small_bag, "--out", target, "--no-plots")
    assert rc == 2 and err.count("\n") == 1, err
    assert "exists and is not a directory" in err and target.read_text() == "x"


def _edit_provenance(bag: Path, change) -> None:
    meta = bag / "metadata.yaml"
    doc = yaml.safe_load(meta.read_text())
    custom = doc["rosbag2_bagfile_information"]["custom_data"]
    prov = json.loads(custom[PROVENANCE_KEY])
    change(prov)
    custom[PROVENANCE_KEY] = json.dumps(prov)
    meta.write_text(yaml.safe_dump(doc))


@pytest.mark.parametrize("name, damage, message", [
    ("leader30", lambda b: _edit_provenance(b, lambda p: p.update(leaders=[30])),
     "leader index 30 is out of range: valid range [0, 29] (n_particles = 30)"),
    ("leader_minus1", lambda b: _edit_provenance(b, lambda p: p.update(leaders=[-1])),
     "leader index -1 is out of range: valid range [0, 29]"),
    ("leader_text", lambda b: _edit_provenance(b, lambda p: p.update(leaders="0")),
     "'leaders' = '0' must be a list of particle indices"),
    ("count_abc", lambda b: (b / "metadata.yaml").write_text(
        (b / "metadata.yaml").read_text().replace("  message_count: 42", "  message_count: abc",
                                                  1)),
     "message_count = 'abc' is not a message count"),
])
def test_analyze_bags_that_lie_one_line_exit_2(tmp_path, capsys, small_bag, name, damage,
                                               message):
    bag = _copy_bag(small_bag, tmp_path / name)
    damage(bag)
    rc, err = _analyze(capsys, bag, "--out", tmp_path / "a", "--no-plots")
    assert rc == 2 and message in err and err.count("\n") == 1, err


def test_analyze_a_bag_with_a_flipped_bit_in_a_chunk(tmp_path, capsys):
    out = tmp_path / "big"
    record_run(load_config("linear_response", {"n_particles": 20000, "steps": 3,
                                               "leader_start": 0}), out)
    mcap_file = out / "big_0.mcap"
    with open(mcap_file, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) == 4                  # 1.1 MB frames, 1 MiB chunks: one per frame
    data = bytearray(mcap_file.read_bytes())
    data[chunks[2].chunk_start_offset + 5000] ^= 0x01
    mcap_file.write_bytes(bytes(data))
    rc, err = _analyze(capsys, out, "--out", tmp_path / "a", "--no-plots")
    assert rc == 2 and err.count("\n") == 1, err
    assert "chunk 3 of 4" in err and "is damaged: CRC mismatch" in err


def test_python_dash_m_cli_reports_sub_command_errors_in_one_line(small_bag):
    """`python -m delay_vicsek_ros.cli` runs cli.py as __main__, a second module whose UserError
    is not the one `analyze`, `reproduce` and `demo` raise: it escaped as a traceback."""
    proc = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", "analyze",
                           str(small_bag), "--window", "abc"], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == ("delay-vicsek: error: --window = 'abc' is not an integer: valid range "
                           "[1, 1000000000]\n")


def test_reproduce_refuses_before_running_when_the_workers_would_not_fit(monkeypatch):
    from delay_vicsek_ros.experiments.reproduce import reproduce_figure

    monkeypatch.setattr(memory, "available_memory", lambda: 2**20)
    with pytest.raises(memory.InsufficientMemory, match=r"2 runs at once x .* the machine has "
                                                        r"1.00 MiB available"):
        reproduce_figure("trajectories", "smoke", jobs=2, cache=None)


def test_a_parts_declared_memory_covers_the_arrays_it_allocates():
    """The estimate adds what the neighbour and dynamics parts declare (``memory``): at least
    the bytes of the arrays the topological search and the inertial spin dynamics allocate,
    and not more than twice them."""
    from delay_vicsek_ros.engine.neighbours.topological import TopologicalWorkspace
    from delay_vicsek_ros.engine.parts import DYNAMICS, NEIGHBOURS

    def array_bytes(obj):
        return sum(v.nbytes for v in vars(obj).values() if isinstance(v, np.ndarray))

    n = 2000
    topo = make_params(n_particles=n, neighbours="topological", n_nearest=7)
    declared = NEIGHBOURS["topological"].memory(topo)
    assert array_bytes(TopologicalWorkspace.allocate(n, 7)) <= declared <= 2 * array_bytes(
        TopologicalWorkspace.allocate(n, 7))
    ism = make_params(n_particles=n, dynamics="inertial_spin", noise=0.0)
    spins = array_bytes(Simulation(ism).model.dynamics)
    assert spins <= DYNAMICS["inertial_spin"].memory(ism) <= 2 * spins
    metric = make_params(n_particles=n, delay=0, delay_distribution="uniform", delay_min=0,
                         delay_max=3)
    assert (memory.variant_bytes(metric.replace(neighbours="topological", n_nearest=7))
            - memory.variant_bytes(metric)) == declared


def test_memory_estimate_counts_a_variant_ring_and_refuses_a_huge_one():
    """Per-particle delays keep a ring of max τ_i + 1 neighbour sums: the estimate counts exactly
    that ring; a distribution that would need terabytes is refused by the schema itself."""
    p = make_params(n_particles=1000, delay=0, delay_distribution="uniform", delay_min=0,
                    delay_max=9)
    ring = Simulation(p).model.ring.nbytes
    assert ring == 10 * 1000 * 2 * 8
    est = memory.estimate_run_memory(p)
    assert est.variant >= ring
    assert est.total - est.variant == memory.estimate_run_memory(make_params(n_particles=1000)).total
    with pytest.raises(ParameterError, match="ring of 100001 neighbour sums"):   # the schema
        make_params(n_particles=10**6, delay=0, delay_distribution="uniform", delay_min=0,
                    delay_max=100000)
