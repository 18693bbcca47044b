"""narrob robot show, narrob robot demo and narrob demo."""

from __future__ import annotations

import imageio.v2 as imageio
import imageio.v3 as iio
from click.testing import CliRunner

from narrob_agent.cli import main


def run(*args):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def test_commands_are_registered():
    import click

    ctx = click.Context(main)
    assert {"robot", "demo"} <= set(main.list_commands(ctx))
    assert set(main.get_command(ctx, "robot").commands) == {"show", "demo"}


def test_show_renders_a_pose_to_png(tmp_path):
    png = tmp_path / "pose.png"
    result = run("robot", "show", "--angles", '{"HeadYaw": 0.5, "LeftArm": [-1.0, 0.3, -1, -0.5, 0]}',
                 "--png", str(png), "--size", "320x240")
    assert result.exit_code == 0, result.output
    assert f"wrote {png}" in result.output
    image = iio.imread(png)
    assert image.shape == (240, 320, 3) and image.std() > 10
    rest = tmp_path / "rest.png"
    assert run("robot", "show", "--png", str(rest), "--size", "320x240").exit_code == 0
    assert (iio.imread(rest) != image).any()  # the pose shows


def test_show_notes_clamped_angles_and_refuses_bad_ones(tmp_path):
    png = tmp_path / "p.png"
    result = run("robot", "show", "--angles", '{"HeadPitch": 2}', "--png", str(png), "--size", "64x48")
    assert result.exit_code == 0 and "HeadPitch 2 is outside its limits; clamped to 0.637045" in result.output
    for angles, message in (('{"HeadYaw": NaN}', "not a finite angle"), ('{"Nose": 1}', "unknown joint"),
                            ("[1, 2]", "expected a JSON object"), ("{bad", "not JSON"),
                            ('{"Head": [1]}', "Head takes 2 number(s)"), ("[" * 100000, "nested too deeply"),
                            ('{"HeadYaw": "0.5"}', "HeadYaw takes 1 number(s)")):
        result = CliRunner().invoke(main, ["robot", "show", "--angles", angles, "--png", str(tmp_path / "x.png")])
        assert result.exit_code == 2, angles
        assert message in result.output, result.output
    assert not (tmp_path / "x.png").exists()


def test_demo_writes_a_video_and_says_where(tmp_path):
    video = tmp_path / "out" / "demo.gif"
    result = run("demo", "--video", str(video), "--fps", "4", "--size", "96x72")
    assert result.exit_code == 0, result.output
    assert f"wrote {video} (20 frames, 5.0 s of motion) in" in result.output
    with imageio.get_reader(video) as reader:
        frames = [f for f in reader]
    assert len(frames) == 20 and frames[0].shape[:2] == (72, 96)
    mp4 = tmp_path / "robot-demo.mp4"
    assert run("robot", "demo", "--video", str(mp4), "--fps", "4", "--size", "96x72").exit_code == 0
    assert mp4.stat().st_size > 1000


def test_show_refuses_booleans_and_reports_an_unwritable_path(tmp_path):
    result = CliRunner().invoke(main, ["robot", "show", "--angles", '{"HeadYaw": true}', "--png",
                                       str(tmp_path / "x.png")])
    assert result.exit_code == 2 and "HeadYaw takes 1 number(s)" in result.output
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    for args in (["robot", "show", "--png", str(blocker / "x.png"), "--size", "64x48"],
                 ["robot", "demo", "--video", str(blocker / "x.gif"), "--fps", "2", "--size", "32x32"]):
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 2, result.output
        assert result.output.startswith("error: ") and "cannot write" in result.output
        assert result.output.count("\n") == 1
