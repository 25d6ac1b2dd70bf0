"""drivers/netns.py re-executes the program that called it (sys.orig_argv), never a module it names."""

from __future__ import annotations

import json
import subprocess
import sys

PRINT = "import json; from drivers.netns import reexec_command; print(json.dumps(reexec_command(['x', '--y'])))"


def _run(cmd, cwd=None) -> list[str]:
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=cwd)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_reexec_of_a_dash_c_program_keeps_its_code_and_replaces_its_arguments():
    assert _run([sys.executable, "-c", PRINT, "old", "args"]) == [sys.executable, "-c", PRINT, "x", "--y"]


def test_reexec_of_a_module_program_runs_that_module_with_interpreter_options(tmp_path):
    (tmp_path / "someprog.py").write_text(PRINT + "\n")
    got = _run([sys.executable, "-X", "utf8", "-m", "someprog", "a"], cwd=tmp_path)
    assert got == [sys.executable, "-X", "utf8", "-m", "someprog", "x", "--y"]


def test_reexec_of_a_script_runs_that_script(tmp_path):
    script = tmp_path / "prog.py"
    script.write_text(PRINT + "\n")
    assert _run([sys.executable, str(script)]) == [sys.executable, str(script), "x", "--y"]


def test_a_rewritten_sys_argv_is_a_clear_error_not_a_wrong_command():
    code = (
        "import sys; from drivers.errors import NetnsError; from drivers.netns import reexec_command\n"
        "sys.argv = ['other', 'thing']\n"
        "try:\n    reexec_command([])\nexcept NetnsError as e:\n    print(e)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "cannot re-execute this program" in r.stdout, r.stdout + r.stderr
