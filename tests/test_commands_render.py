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
