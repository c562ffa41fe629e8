"""The documentation and the Foxglove layout against the code.

* every relative link (and anchor) in README.md, docs/*.md, REPRODUCTION.md and OUTLOOK.md points
  to something that exists (anchors as GitHub makes them from headings, or ``<a id>``);
* every ```bash block of README.md and docs/*.md runs as printed, in order, in a fresh copy of
  the checkout (see ``test_every_command_block_runs_as_printed``);
* the README's picture is a small movie frame sequence, its two commands are the scripts, and every
  ``delay-vicsek COMMAND`` and ``--flag`` that the README and docs/watching.md show exists;
* config/foxglove/flock.json is what the generator (Foxglove SDK classes + our topic tables)
  writes, its mosaic names every panel once, its topics are ours, and a bag opens with the mcap
  reader and its ROS 2 decoder with the layout's 3D topic as a PoseArray.
"""
from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from delay_vicsek_ros.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [ROOT / "README.md", *DOCS]
REPORTS = [ROOT / "REPRODUCTION.md", ROOT / "OUTLOOK.md"]
ANCHOR_TAG = re.compile(r'<a id="([^"]+)"></a>')
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading (code spans and emphasis marks dropped; the
    underscores of words such as ``rule_analyses`` kept)."""
    text = re.sub(r"`|\*|(?<!\w)_+|_+(?!\w)", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    out, seen = set(), {}
    in_code = False
    for line in page.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            in_code = not in_code
        if not in_code:
            out.update(ANCHOR_TAG.findall(line))
        if in_code or not line.startswith("#"):
            continue
        s = slug(line.lstrip("#"))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    return LINK.findall(text)


@pytest.mark.parametrize("page", PAGES + REPORTS, ids=lambda p: p.name)
def test_relative_links_resolve(page):
    found = links(page)
    for target in found:
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        assert dest.exists(), f"{page.name}: link to {target!r}: {dest} does not exist"
        if anchor:
            assert dest.suffix == ".md", f"{page.name}: anchor into non-Markdown {target!r}"
            assert anchor in anchors(dest), \
                f"{page.name}: link {target!r}: no heading with anchor #{anchor} in {dest.name}"


def test_link_checker_catches_a_broken_link(tmp_path):
    page = tmp_path / "x.md"
    page.write_text("# Top\n\nsee [a](missing.md) and [b](#top) and [c](#nowhere)\n\n"
                    '<a id="fig"></a>\n\n## fig — Fig. 1: a `rule_analyses/x.py` _note_\n')
    assert links(page) == ["missing.md", "#top", "#nowhere"]
    assert "top" in anchors(page) and "nowhere" not in anchors(page)
    assert {"fig", "fig--fig-1-a-rule_analysesxpy-note"} <= anchors(page)


def test_readme_is_one_screen_with_the_two_commands_and_a_picture():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 60
    for cmd in ("bash scripts/main.sh", "bash scripts/test.sh"):
        assert cmd in readme
        assert (ROOT / cmd.split()[1]).is_file()
    images = [t for t in LINK.findall(readme) if t.endswith((".gif", ".png"))]
    assert images, "README shows no picture"
    from delay_vicsek_ros.viz.movie import read_movie

    for image in images:
        path = ROOT / image
        assert path.stat().st_size < 2_000_000
        frames, _ = read_movie(path, max_frames=12)
        assert len(frames) == 12 and frames.std() > 20  # an animation, not a blank
        assert (frames[-1] != frames[0]).any()


def _commands(page: Path) -> list[list[str]]:
    """The argv of every ``delay-vicsek ...`` line in the code blocks of a page."""
    out = []
    for block in re.findall(r"```bash\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.S):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if "delay-vicsek " in line:
                argv = shlex.split(line[line.index("delay-vicsek ") + len("delay-vicsek "):])
                out.append(argv)
    return out


@pytest.mark.parametrize("page", [ROOT / "README.md", ROOT / "docs" / "watching.md"],
                         ids=lambda p: p.name)
def test_documented_commands_parse(page):
    parser = build_parser()
    commands = _commands(page)
    assert commands
    for argv in commands:
        try:
            args = parser.parse_args(argv)
        except SystemExit:
            pytest.fail(f"{page.name}: 'delay-vicsek {' '.join(argv)}' does not parse")
        assert args.command == argv[0]


def test_watching_documents_every_option():
    text = (ROOT / "docs" / "watching.md").read_text(encoding="utf-8")
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("animate", "view"):
        for action in sub.choices[name]._actions:
            for flag in action.option_strings:
                if flag.startswith("--") and flag != "--help":
                    assert f"`{flag}`" in text, f"docs/watching.md lacks {name} {flag}"


# ------------------------------------------------------------------------- Foxglove layout
def _leaves(node):
    if isinstance(node, str):
        return [node]
    assert set(node) <= {"first", "second", "direction", "splitPercentage"}, node
    assert node["direction"] in ("row", "column")
    return _leaves(node["first"]) + _leaves(node["second"])


def test_foxglove_layout_is_current_and_well_formed():
    from delay_vicsek_ros.batch import POSES_TOPIC
    from delay_vicsek_ros.viz import foxglove_layout
    from delay_vicsek_ros.viz.view import TOPICS

    path = Path(foxglove_layout.layout_path())
    assert path == ROOT / "config" / "foxglove" / "flock.json" or \
        path.resolve() == (ROOT / "config" / "foxglove" / "flock.json").resolve()
    committed = path.read_text(encoding="utf-8")
    assert committed == foxglove_layout.render(), \
        "flock.json is stale: run python -m delay_vicsek_ros.viz.foxglove_layout"
    layout = json.loads(committed)
    assert set(layout) == {"configById", "layout", "globalVariables", "userNodes",
                           "playbackConfig"}
    leaves = _leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"]) and len(leaves) == len(set(leaves))
    kinds = {pid.split("!")[0] for pid in layout["configById"]}
    assert kinds == {"3D", "Plot", "RawMessages"}
    three_d = layout["configById"]["3D!flock"]
    assert list(three_d["topics"]) == [POSES_TOPIC] == ["/" + TOPICS["poses"][0]]
    assert three_d["followTf"] == "world"  # params' default frame_id
    from delay_vicsek_ros.nodes.interface import RECORDED_BY_DEFAULT, STAMPED_FIELDS

    series = [s for pid, c in layout["configById"].items() if pid.startswith("Plot")
              for s in c["paths"]]
    assert series
    for s in series:   # a recorded stamped topic, the component that holds the labelled field
        topic, _, path = s["value"].partition(".")
        assert topic[1:] in RECORDED_BY_DEFAULT and topic[1:] in STAMPED_FIELDS
        assert STAMPED_FIELDS[topic[1:]]["xyz".index(path[-1])] == s["label"]
        assert s["timestampMethod"] == "headerStamp"
    assert {"value": "/analysis/stamped/order.vector.z", "label": "polarization"}.items() <= \
        next(s for s in series if s["label"] == "polarization").items()
    assert layout["configById"]["RawMessages!status"]["topicPath"] == "/" + TOPICS["status"][0]
    # another namespace moves every topic
    other = json.loads(foxglove_layout.render("/flockA"))
    assert list(other["configById"]["3D!flock"]["topics"]) == ["/flockA/flock/poses"]


def test_a_bag_opens_with_the_mcap_reader_and_ros2_decoder(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from delay_vicsek_ros import make_params
    from delay_vicsek_ros.batch import POSES_TOPIC, record_run

    p = make_params(n_particles=12, steps=5, leader_rule="kick", turn_angle=0.5)
    record_run(p, tmp_path / "bag")
    (mcap_file,) = (tmp_path / "bag").glob("*.mcap")
    with open(mcap_file, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert schemas[POSES_TOPIC] == "geometry_msgs/msg/PoseArray"
        decoded = list(reader.iter_decoded_messages(topics=[POSES_TOPIC]))
    assert len(decoded) == 6
    msg = decoded[-1].decoded_message
    assert len(msg.poses) == 12 and msg.header.frame_id == "world"
    assert decoded[-1].message.log_time == 5 * p.time_step_ns  # sim time on the time axis


# ------------------------------------------------------------------ every command block, run
#: ``<!-- docs-test: skip: REASON -->`` on the line before a ```bash block: the block is not run
#: (a live ROS graph, a long run, the network), only checked (every command parses)
SKIP = re.compile(r"^<!--\s*docs-test:\s*skip:\s*(\S.*?)\s*-->\s*$")
#: programs of skipped blocks that are not ours to check (shell built-ins, other tools)
EXTERNAL = {"git", "pip", "colcon", "sudo", "apt", "rosdep", "source", ".", "cd", "mkdir", "ln",
            "touch", "printf", "echo", "cp", "cat", "export", "dask"}
SHELL_WORDS = {"for", "do", "done", "in", "if", "then", "else", "fi", "#"}
#: what the blocks need besides the checkout: the documented size of --quick for checks
ENV = {"DELAY_VICSEK_QUICK_SIZE": "smoke"}


def command_blocks(page: Path) -> list[tuple[int, str, str | None]]:
    """(line number, text, skip reason or None) of every ```bash block of ``page``."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        if lines[i].strip() == "```bash":
            m = SKIP.match(lines[i - 1]) if i else None
            j = next(k for k in range(i + 1, len(lines)) if lines[k].startswith("```"))
            out.append((i + 1, "\n".join(lines[i + 1:j]) + "\n", m.group(1) if m else None))
            i = j
        i += 1
    return out


def shell_commands(block: str) -> tuple[list[list[str]], bool]:
    """The simple commands of a block (continuations joined, comments dropped, split at
    ``&&``, ``;``, ``|`` and redirections), and whether the block is only simple commands (one
    per line, no operator, no ``$``: what runs the same without a shell, but for globbing)."""
    out, simple = [], True
    for line in block.replace("\\\n", " ").splitlines():
        lex = shlex.shlex(line, posix=True, punctuation_chars=True)
        lex.whitespace_split, lex.commenters = True, "#"
        tokens = list(lex)
        simple &= not any(t in (";", "&&", "||", "|", ">", ">>", "<", "&") or "$" in t
                          for t in tokens)
        argv: list[str] = []
        for tok in tokens + [";"]:
            if tok in (";", "&&", "||", "|", ">", ">>", "<", "&"):
                if argv:
                    out.append(argv)
                argv = [] if tok not in (">", ">>", "<") else ["#redirect"]
            else:
                argv.append(tok)
    return [a for a in out if a[0] != "#redirect"], simple


def _check_parses(argv: list[str], where: str) -> None:
    """A command of a skipped block: ours parse (argparse, the launch file's arguments, the
    topic table, console scripts, modules, scripts); others are left to their tools."""
    prog = os.path.basename(argv[0])
    if prog in SHELL_WORDS or re.match(r"^[A-Za-z_]\w*=", argv[0]):
        return
    if prog == "delay-vicsek":
        try:
            args = build_parser().parse_args(argv[1:])
        except SystemExit:
            pytest.fail(f"{where}: {shlex.join(argv)!r} does not parse")
        assert args.command == argv[1]
    elif prog in ("bash", "sh"):
        script = ROOT / argv[1]
        assert script.is_file(), f"{where}: no script {argv[1]}"
        assert subprocess.run(["bash", "-n", str(script)]).returncode == 0, where
    elif prog == "python" and argv[1] == "-m":
        import importlib.util

        assert importlib.util.find_spec(argv[2]) is not None, f"{where}: no module {argv[2]}"
    elif prog == "ros2":
        _check_ros2(argv, where)
    else:
        assert prog in EXTERNAL, f"{where}: unknown program {argv[0]!r} in {shlex.join(argv)!r}"


def _check_ros2(argv: list[str], where: str) -> None:
    from delay_vicsek_ros.nodes.interface import TOPICS

    verb = argv[1:3]
    if verb[0] in ("launch", "run"):
        assert argv[2] == "delay_vicsek_ros", where
    if verb[0] == "launch":
        text = (ROOT / "launch" / argv[3]).read_text(encoding="utf-8")
        declared = set(re.findall(r'DeclareLaunchArgument\(\s*"(\w+)"', text))
        for arg in argv[4:]:
            assert arg.split(":=")[0] in declared, f"{where}: {argv[3]} declares no {arg!r}"
    elif verb[0] == "run":
        scripts = re.findall(r'"(\w+) = delay_vicsek_ros\.', (ROOT / "setup.py").read_text())
        assert argv[3] in scripts, f"{where}: no console script {argv[3]!r}"
    elif verb == ["topic", "pub"] or verb == ["topic", "echo"]:
        rest = [a for a in argv[3:] if not a.startswith("-")]
        topic = TOPICS.get(rest[0].lstrip("/"))
        assert topic is not None, f"{where}: no topic {rest[0]!r} in the interface table"
        if verb[1] == "pub":
            assert rest[1] == topic.type, f"{where}: {rest[0]} is a {topic.type}"
    else:
        pytest.fail(f"{where}: unchecked ros2 command {shlex.join(argv)!r}")


def fresh_copy(dest: Path) -> Path:
    """The checkout's files (tracked, and new ones not ignored) at ``dest``, as a git repository
    with one commit, and ``.venv/bin`` wrappers (delay-vicsek, python) that run this
    interpreter on this checkout's package (its compiled cache: the copy is not compiled)."""
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, capture_output=True, check=True).stdout.decode().split("\0")
    for name in filter(None, files):
        src = ROOT / name
        if src.is_symlink():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            os.symlink(os.readlink(src), dest / name)
        elif src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    git = ["git", "-c", "user.name=docs", "-c", "user.email=docs@invalid"]
    subprocess.run(git + ["init", "-q"], cwd=dest, check=True)
    subprocess.run(git + ["add", "-A"], cwd=dest, check=True)
    subprocess.run(git + ["commit", "-q", "-m", "clone"], cwd=dest, check=True)
    bin_dir = dest / ".venv" / "bin"
    bin_dir.mkdir(parents=True)
    for name, tail in (("python", '"$@"'), ("delay-vicsek", '-m delay_vicsek_ros.cli "$@"')):
        (bin_dir / name).write_text(
            f'#!/bin/sh\nPYTHONPATH="{ROOT}${{PYTHONPATH:+:$PYTHONPATH}}" '
            f'exec "{sys.executable}" -P {tail}\n')
        (bin_dir / name).chmod(0o755)
    return dest


def _run_simple(commands, env: dict, where: str) -> None:
    """A block of simple commands, one after the other as the shell would (after its globbing):
    ``delay-vicsek ARGS`` through the command's ``main`` in this process (no interpreter
    start-up per command), anything else (``cp``, ...) as a process."""
    import contextlib
    import glob
    import io

    from delay_vicsek_ros.cli import main

    for argv in commands:
        args = []
        for a in argv:
            matches = sorted(glob.glob(a)) if any(c in a for c in "*?[") else []
            args += matches or [a]
        if os.path.basename(argv[0]) != "delay-vicsek":
            proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=60)
            assert proc.returncode == 0, f"{where}: {shlex.join(argv)!r}: {proc.stderr[-2000:]}"
            continue
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(args[1:])
            except SystemExit as exc:
                rc = exc.code
        assert rc == 0, (f"{where}: {shlex.join(argv)!r} exited {rc}:\n"
                         f"{out.getvalue()[-2000:]}\n{err.getvalue()[-3000:]}")


def test_command_blocks_are_found_and_split(tmp_path):
    page = tmp_path / "x.md"
    page.write_text("a\n```bash\nx --a 1 \\\n  --b 2   # note\n```\n"
                    "<!-- docs-test: skip: live -->\n```bash\ny | grep z && w > f; v\n```\n")
    (b1, b2) = command_blocks(page)
    assert b1[0] == 2 and b1[2] is None and b2[2] == "live"
    assert shell_commands(b1[1]) == ([["x", "--a", "1", "--b", "2"]], True)
    assert shell_commands(b2[1]) == ([["y"], ["grep", "z"], ["w"], ["v"]], False)
    assert shell_commands("a -> b  # x -> y\n")[1] is False
    assert shell_commands("a --out x  # x -> y\n")[1] is True
    with pytest.raises(pytest.fail.Exception, match="does not parse"):
        _check_parses([".venv/bin/delay-vicsek", "run", "--set", "delay=5"], "x")
    with pytest.raises(AssertionError, match="unknown program"):
        _check_parses(["delay-vicsk", "run"], "x")
    with pytest.raises(AssertionError, match="declares no"):
        _check_parses(["ros2", "launch", "delay_vicsek_ros", "demo.launch.py", "scenaro:=x"], "x")
    with pytest.raises(AssertionError, match="is a"):
        _check_parses(["ros2", "topic", "pub", "--once", "/leader/kick", "std_msgs/msg/String",
                       "{}"], "x")


@pytest.mark.parametrize("page", [p for p in PAGES if command_blocks(p)], ids=lambda p: p.name)
def test_every_command_block_runs_as_printed(page, tmp_path, monkeypatch):
    """A new user's path: in a fresh copy of the checkout, every ```bash block of the page runs
    as printed, in order (blocks of simple commands line by line, ``delay-vicsek`` through the
    command's ``main``; others through bash, with ``.venv/bin`` first on PATH), with ``DELAY_VICSEK_QUICK_SIZE=smoke`` (the
    documented check size of ``--quick``); a block marked ``docs-test: skip`` is only parsed.
    Afterwards ``git status`` of the copy is clean: no committed file was changed and every new
    file is in an ignored path."""
    from conftest import new_domain_id, ros_env_for

    blocks = command_blocks(page)
    copy = fresh_copy(tmp_path / "clone")
    env = ros_env_for(new_domain_id()) | ENV
    env["PATH"] = f"{copy / '.venv' / 'bin'}{os.pathsep}{env['PATH']}"
    env.pop("PYTHONPATH", None)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    monkeypatch.chdir(copy)
    for line, block, skip in blocks:
        where = f"{page.name}:{line}"
        commands, simple = shell_commands(block)
        if skip is not None:
            for argv in commands:
                _check_parses(argv, where)
            continue
        if simple:
            _run_simple(commands, env, where)
        else:
            proc = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", block], cwd=copy,
                                  env=env, capture_output=True, text=True, timeout=300)
            assert proc.returncode == 0, \
                f"{where}: exit {proc.returncode}\n{block}\n{proc.stdout[-2000:]}{proc.stderr[-3000:]}"
    status = subprocess.run(["git", "status", "--porcelain"], cwd=copy, capture_output=True,
                            text=True, check=True).stdout
    assert status == "", f"{page.name}: the commands left files git would see:\n{status}"
