"""The documentation and the Foxglove layout against the code.

* every relative link (and anchor) in README.md and docs/*.md points to something that exists;
* the README's picture is a small movie frame sequence, its two commands are the scripts, and every
  ``delay-vicsek COMMAND`` and ``--flag`` that the README and docs/watching.md show exists;
* config/foxglove/flock.json is what the generator (Foxglove SDK classes + our topic tables)
  writes, its mosaic names every panel once, its topics are ours, and a bag opens with the mcap
  reader and its ROS 2 decoder with the layout's 3D topic as a PoseArray.
"""
from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest

from delay_vicsek_ros.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [ROOT / "README.md", *DOCS]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    out, seen = set(), {}
    in_code = False
    for line in page.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            in_code = not in_code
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


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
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
    page.write_text("# Top\n\nsee [a](missing.md) and [b](#top) and [c](#nowhere)\n")
    assert links(page) == ["missing.md", "#top", "#nowhere"]
    assert "top" in anchors(page) and "nowhere" not in anchors(page)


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
