"""The README's Quick start shows exactly the Makefile's two commands, and they do what it says."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _targets():
    text = (ROOT / "Makefile").read_text()
    return {m.group(1): m.group(2) for m in re.finditer(r"^(\w[\w-]*):[^\n]*\n((?:\t[^\n]*\n)+)", text, re.M)}


def test_quick_start_shows_make_run_and_make_test_first():
    text = (ROOT / "README.md").read_text()
    qs = text.split("## Quick start", 1)[1]
    block = re.search(r"```\w*\n(.*?)```", qs, re.S).group(1).split("\n")
    cmds = [l.strip() for l in block if l.strip()]
    assert cmds[:2] == ["make run", "make test"]


def test_makefile_has_both_targets_creating_the_venv():
    t = _targets()
    assert "run" in t and "test" in t
    text = (ROOT / "Makefile").read_text()
    assert re.search(r"^run: \$\(VENV\)/\.installed", text, re.M)
    assert re.search(r"^test: \$\(VENV\)/\.installed-test", text, re.M)
    assert "-m venv" in text and "pip install" in text


def test_readme_says_what_make_run_runs():
    t = _targets()
    run_cmd = t["run"].strip().split("\n")[-1].strip()
    run_cmd = run_cmd.replace("$(BIN)/", "")
    text = (ROOT / "README.md").read_text()
    assert run_cmd in text, f"README must name the command `make run` runs: {run_cmd}"
    assert "pytest" in t["test"]


def test_ci_calls_make_test():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "make test" in ci
