"""The README is the front door: its Python example runs and its links point at files that exist."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_python_examples_run(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})  # noqa: S102 - the project's own example
    out = capsys.readouterr().out
    assert "STABLE" in out or "UNSTABLE" in out or "UNKNOWN" in out


def test_relative_links_exist():
    links = re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", README)
    assert links
    missing = [link for link in links if not (ROOT / link).exists()]
    assert not missing, missing


def test_the_test_command_is_what_ci_runs():
    assert "make test" in README
    assert (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1].strip() == "make test"
