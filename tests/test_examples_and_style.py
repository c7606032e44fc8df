"""The examples run and the code passes the linter, so neither can rot."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.parametrize("script", ["single_arm_circle.py", "controller_loop.py", "noisy_loop.py"])
def test_example_runs(script):
    out = subprocess.run(
        [sys.executable, os.path.join(ROOT, "examples", script)], capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr
    assert "rad" in out.stdout


def test_example_experiment_file_runs(tmp_path, capsys):
    """The shipped example is a good run: tracked inside the limits, exit 0, one line saying so."""
    import json

    from ndso.cli import main

    assert main(["run", os.path.join(ROOT, "examples", "my_square.yaml"), "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and out.startswith("my-square: tracked") and "infeasible instants 0," in out
    s = json.loads((tmp_path / "summary.json").read_text())["my-square"]
    assert s["outcome"]["ok"] and s["infeasible_steps"] == 0


def test_ruff_is_clean():
    out = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "src", "tests", "benchmarks", "examples"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout


def test_readme_python_example_runs(tmp_path, monkeypatch):
    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    code = text.split("## Using it from Python")[1].split("```python")[1].split("```")[0]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "run.npz").exists() and (tmp_path / "run.csv").exists()


def test_types_check():
    """mypy on src/ndso with the settings of pyproject.toml: no errors, no unused `type: ignore`."""
    out = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout[-3000:]


def _anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: lower case, punctuation dropped, spaces as hyphens."""
    import re

    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_every_relative_link_of_the_readme_and_docs_reaches_its_file_and_heading():
    import re

    pages = ["README.md"] + [os.path.join("docs", f) for f in sorted(os.listdir(os.path.join(ROOT, "docs")))
                             if f.endswith(".md")]  # fmt: skip
    broken = []
    for page in pages:
        text = open(os.path.join(ROOT, page), encoding="utf-8").read()
        for target, anchor in re.findall(r"(?<!\\)\[[^\]\n]*\]\(([^)#\s]*)(?:#([^)\s]+))?\)", text):
            if target.startswith(("http://", "https://", "mailto:")) or (not target and not anchor):
                continue
            path = os.path.normpath(os.path.join(ROOT, os.path.dirname(page), target)) if target else \
                os.path.join(ROOT, page)  # fmt: skip
            if not os.path.exists(path):
                broken.append(f"{page}: {target}")
            elif anchor and path.endswith(".md"):
                headings = re.findall(r"^#+ (.+)$", open(path, encoding="utf-8").read(), re.M)
                if anchor not in {_anchor(h) for h in headings}:
                    broken.append(f"{page}: {target}#{anchor}")
    assert not broken, broken
