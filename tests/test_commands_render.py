"""The ``epiopt render`` command: the PNG it writes is the rendered image, and its errors."""

from __future__ import annotations

import cv2
import numpy as np
from factories import desired_pose, paper_scene

from epiopt.cli import main as cli_main
from epiopt.rendering import render


def test_render_command(tmp_path, capsys):
    out = tmp_path / "view.png"
    assert cli_main(["render", "--pose", "1", "0", "180", "--out", str(out)]) == 0
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    expected = render(paper_scene(), desired_pose(), dtype=np.uint8)
    assert np.array_equal(img, expected)
    assert cli_main(["render", "--pose", "1", "0", "180", "--out", str(tmp_path / "x.jpg")]) == 2
    assert cli_main(["render", "--scene", str(tmp_path / "none.toml"), "--pose", "1", "0",
                     "180", "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_out_is_checked_before_rendering_and_never_replaces_a_file(tmp_path, capsys):
    pose = ["--pose", "1", "0", "180"]
    existing = tmp_path / "mine.png"
    existing.write_bytes(b"not epiopt's")
    folder = tmp_path / "adir.png"
    folder.mkdir()
    for out, what in ((existing, "already exists"), (folder, "is a folder"),
                      (tmp_path / "nodir" / "x.png", "does not exist"),
                      (tmp_path / "noext", "no file extension")):
        assert cli_main(["render", *pose, "--out", str(out)]) == 2, out
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--out" in err and what in err, err
    assert existing.read_bytes() == b"not epiopt's"
    assert cli_main(["render", *pose, "--out", str(existing), "--overwrite"]) == 0
    assert f"wrote {existing}" in capsys.readouterr().out
    img = cv2.imread(str(existing), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(img, render(paper_scene(), desired_pose(), dtype=np.uint8))


def test_a_write_that_fails_after_the_check_is_one_epiopt_line(tmp_path, monkeypatch, capfd):
    """Writing fails although the check passed (the folder went away meanwhile): one
    epiopt error line, no OpenCV warning line before it (OpenCV writes to fd 2)."""
    from pathlib import Path

    import epiopt.commands.render as render_command

    monkeypatch.setattr(render_command, "check_output_file",
                        lambda path, *args, **kwargs: Path(path))
    target = tmp_path / "gone" / "x.png"
    assert cli_main(["render", "--pose", "1", "0", "180", "--out", str(target)]) == 2
    err = capfd.readouterr().err
    assert err.startswith("epiopt: error: --out: could not write"), err
    assert err.count("\n") == 1 and "WARN" not in err


def test_a_pose_out_of_range_is_refused_before_rendering(tmp_path, capfd):
    out = tmp_path / "x.png"
    assert cli_main(["render", "--pose", "0", "-1e300", "180", "--out", str(out)]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and "--pose: pose out of range: Y" in err, err
    assert not out.exists()


def test_a_scene_camera_with_its_principal_point_outside_the_image_is_refused(tmp_path,
                                                                               capsys):
    scene = tmp_path / "cam.toml"
    text = ("[camera]\nfu = 400.0\nfv = 400.0\nu0 = {u0}\nv0 = {v0}\nwidth = 320\n"
            "height = 240\n[[objects]]\nkind = \"sphere\"\ncenter = [0.0, 0.25, -0.35]\n"
            "radius = 0.12\n")
    out = tmp_path / "x.png"
    scene.write_text(text.format(u0=5000.0, v0=-3000.0))
    assert cli_main(["render", "--scene", str(scene), "--pose", "1", "0", "180", "--out",
                     str(out)]) == 2
    err = capsys.readouterr().err
    assert "cam.toml [camera]" in err and "(5000, -3000) px lies outside" in err
    assert not out.exists()
    scene.write_text(text.format(u0=320.0, v0=0.0))  # the image's corner: accepted
    assert cli_main(["render", "--scene", str(scene), "--pose", "1", "0", "180", "--out",
                     str(out)]) == 0
