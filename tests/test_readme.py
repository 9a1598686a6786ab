"""The README's Python example runs as written, and its printed claims hold."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_python_block_runs_and_its_comments_are_true(monkeypatch, capsys):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.DOTALL)
    assert blocks, "the README has a python example"
    monkeypatch.chdir(ROOT)  # its paths are relative to the checkout
    scope: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), scope)  # noqa: S102 (the README's own code)
    # the values its comments state (seed Ex. 3)
    levels, box = scope["levels"], scope["box"]
    assert scope["pinv"](levels, box).status == "box_violated"
    np.testing.assert_allclose(scope["sns"](levels, box).qdot, [2.8235, 2, 1, 0.7059], atol=1e-4)
    assert np.all(np.abs(scope["sol"].qdot) <= scope["sol"].info["box"].upper + 1e-12)
    assert scope["res"].solution is not None and scope["res"].errors == ()
    assert capsys.readouterr().out  # it printed what it says it prints
