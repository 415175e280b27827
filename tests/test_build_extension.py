"""scripts/build_extension.py: a missing Blender is one line and exit 2, before any download."""

import os
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(REPO, "scripts", "build_extension.py")


def _build(*args, path):
    env = dict(os.environ, PATH=path)
    return subprocess.run([sys.executable, SCRIPT, *args], env=env, capture_output=True,
                          text=True, timeout=60)


def test_without_blender_on_path_one_line_exit_2(tmp_path):
    done = _build("--out-dir", str(tmp_path / "dist"), path=str(tmp_path))  # no blender there
    assert done.returncode == 2, done.stderr
    assert done.stdout == ""  # no pip download ran ("+ ... pip download" is echoed)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "'blender' not found" in lines[0] and "--blender" in lines[0]
    assert not (tmp_path / "dist").exists()


def test_a_blender_command_that_does_not_exist_one_line_exit_2(tmp_path):
    done = _build("--blender", str(tmp_path / "no-such-blender"), path=os.environ["PATH"])
    assert done.returncode == 2 and done.stdout == ""
    assert len(done.stderr.strip().splitlines()) == 1 and "not found" in done.stderr
