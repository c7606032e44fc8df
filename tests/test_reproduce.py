"""The paper's experiments through the public API and the CLI: claims, files, the CSV as truth."""

import csv
import json
import os

import numpy as np
import pytest

from ndso.cli import main
from ndso.config import load_experiment, shipped_ids
from ndso.report.claims import NOT_APPLICABLE
from ndso.report.reproduce import reproduce

IDS = ["4.1-cycles", "4.1-cycles-set1", "4.1-set1", "4.1-set2", "4.1-set3", "4.1-set4", "4.2", "4.3", "4.4", "4.5"]
OUTCOMES = {
    "4.1-cycles": "tracked-limits-active", "4.1-cycles-set1": "limit-broken",
    "4.1-set1": "tracked-limits-active", "4.1-set2": "limit-broken", "4.1-set3": "tracked-limits-active",
    "4.1-set4": "tracked-limits-active", "4.2": "tracked", "4.3": "tracked-limits-active", "4.4": "limit-broken",
    "4.5": "tracked-limits-active",
}  # fmt: skip


@pytest.fixture(scope="session")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    summary = reproduce(out)
    return out, summary


def claims(summary, exp_id):
    return {c["claim"]: c for c in summary[exp_id]["claims"]}


def test_every_experiment_is_shipped_and_judged(reproduced):
    out, summary = reproduced
    assert shipped_ids() == IDS
    on_disk = json.loads((out / "summary.json").read_text())
    assert sorted(on_disk) == sorted(IDS)
    for i in IDS:
        assert on_disk[i]["claims"]
        for c in on_disk[i]["claims"]:  # judged, or n/a only where the metric does not apply
            assert isinstance(c["holds"], bool) or (c["holds"] is None and c["measured"] == NOT_APPLICABLE), c
        assert on_disk[i]["outcome"]["class"] == OUTCOMES[i], i
        for f in ("trajectory.csv", "setup.json", "3d.png", "joints.png", "error.png", "path.png"):
            assert (out / i / f).stat().st_size > 0
    for f in (
        "report.md",
        "report.html",
        "tables/drift_4.1-set4_table3.csv",
        "comparisons/set2_vs_set4_acceleration.png",
    ):
        assert (out / f).stat().st_size > 0
    assert "data:image/png;base64," in (out / "report.html").read_text()


def test_monte_carlo_and_cycles_in_the_summary(reproduced):
    out, s = reproduced
    mc = s["4.5"]["monte_carlo"]
    assert {"runs", "failed", "failure_rate", "ci95", "worst_seeds", "by_class"} <= set(mc)
    assert (mc["runs"], mc["failed"]) == (1000, 23) and mc["check"]["matched"] and len(mc["check"]["seeds"]) == 6
    robust = next(c for c in s["4.5"]["claims"] if c["claim"].startswith("§4.5 robust"))
    assert robust["holds"] is False and robust["measured"]["failure_rate"] == pytest.approx(0.023)
    report = (out / "report.md").read_text()
    assert "Failure rate **2.30 %**" in report and "6 of the stored seeds" in report
    c4, c1 = s["4.1-cycles"]["cycles"], s["4.1-cycles-set1"]["cycles"]
    assert len(c4["cumulative"]) == 10 and max(c4["cumulative"]) < 1.1 * c4["cumulative"][0]
    assert min(c1["per_cycle"]) > 10 * max(c4["per_cycle"][1:])
    assert (out / "tables" / "drift_per_cycle.md").stat().st_size > 0
    assert (out / "comparisons" / "drift_per_cycle.png").stat().st_size > 0


def test_paper_section6_outcomes(reproduced):
    _, s = reproduced
    for i, drift_ceiling, err_ceiling in (("4.1-set4", 6.2e-3, 6e-4), ("4.2", 2.4e-3, 3e-4), ("4.3", 6.2e-3, 6e-4)):
        assert max(s[i]["max_limit_excess"].values()) <= 1e-9, i
        assert max(abs(v) for a in s[i]["drift_rad"].values() for v in a) < drift_ceiling, i
        assert max(s[i]["max_position_error_m"].values()) < err_ceiling, i
    drift = {i: max(abs(v) for a in s[i]["drift_rad"].values() for v in a) for i in ("4.1-set1", "4.1-set4")}
    assert drift["4.1-set1"] >= 10 * drift["4.1-set4"]
    assert s["4.1-set2"]["max_limit_excess"]["acceleration"] > 0
    c3 = claims(s, "4.1-set3")
    assert all(c["holds"] for c in c3.values())  # larger than set 4's, and growing
    assert s["4.4"]["max_limit_excess"]["acceleration"] > 0
    assert s["4.5"]["max_limit_excess"]["acceleration"] <= 1e-9
    assert max(s["4.5"]["max_position_error_m"].values()) < 1e-3
    assert s["4.1-set4"]["infeasible_steps"] == 0
    assert s["4.4"]["infeasible_steps"] is None  # the pseudo-inverse has no box: n/a, not 0
    c44 = claims(s, "4.4")
    grows = next(c for k, c in c44.items() if k.startswith("pseudo-inverse position error grows"))
    assert not grows["holds"] and grows["measured"]["ratio"] < 1.5  # +7 %: not growth


def test_summary_is_exactly_what_the_csv_gives(reproduced):
    out, s = reproduced
    for i in ("4.1-set2", "4.1-set4", "4.4"):
        with open(out / i / "trajectory.csv") as fh:
            rows = list(csv.reader(fh))
        head, data = rows[0], np.array(rows[1:], dtype=float)
        col = {h: data[:, k] for k, h in enumerate(head)}
        setup = json.loads((out / i / "setup.json").read_text())
        lim = setup["system"]["limits"]
        exc = {"angle": 0.0, "velocity": 0.0, "acceleration": 0.0}
        for arm in ("L", "R"):
            q = np.column_stack([col[f"{arm}.q{j}"] for j in range(1, 8)])
            assert s[i]["drift_rad"][arm] == (q[-1] - q[0]).tolist()
            eps = np.column_stack([col[f"{arm}.rd_{a}"] - col[f"{arm}.r_{a}"] for a in "xyz"])
            assert s[i]["max_position_error_m"][arm] == float(np.linalg.norm(eps, axis=1).max())
            assert s[i]["final_position_error_m"][arm] == float(np.linalg.norm(eps, axis=1)[-1])
            for level, pre in (("angle", "q"), ("velocity", "dq"), ("acceleration", "ddq")):
                x = np.column_stack([col[f"{arm}.{pre}{j}"] for j in range(1, 8)])
                e = max(np.max(x - lim[arm][f"{level}_upper"]), np.max(lim[arm][f"{level}_lower"] - x), 0.0)
                exc[level] = max(exc[level], float(e))
        assert s[i]["max_limit_excess"] == exc


def test_setup_recomputes_positions(reproduced):
    """setup.json holds what is needed to recompute f(θ) without ndso's presets."""
    from ndso.robot import DHTable, SerialChain

    out, _ = reproduced
    setup = json.loads((out / "4.2" / "setup.json").read_text())
    with open(out / "4.2" / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    head, last = rows[0], np.array(rows[-1], dtype=float)
    for arm in setup["system"]["arms"]:
        chain = SerialChain(DHTable.from_rows(arm["dh"]), np.array(arm["transform_base_to_world"]))
        q = [last[head.index(f"{arm['name']}.q{j}")] for j in range(1, 8)]
        r = [last[head.index(f"{arm['name']}.r_{a}")] for a in "xyz"]
        np.testing.assert_allclose(chain.position(q), r, atol=1e-12)


def test_cli_lists_experiments(capsys):
    assert main(["experiments"]) == 0
    out = capsys.readouterr().out
    assert all(i in out for i in IDS)


def test_cli_errors_are_one_line_with_exit_2(tmp_path, capsys):
    assert main(["reproduce", "--only", "4.9", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown experiment id '4.9'; valid ids: 4.1-cycles, 4.1-cycles-set1, " in err
    bad = tmp_path / "bad.yaml"
    text = open(load_experiment("4.2").spec["_file"]).read().replace("rho_v: 100", "rho_vv: 100")
    bad.write_text(text)
    assert main(["run", str(bad), "--out", str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err
    line = [i + 1 for i, t in enumerate(text.splitlines()) if "rho_vv" in t][0]
    assert f"{bad}:{line}: unknown key 'rho_vv' in scheme (did you mean 'rho_v'?)" in err
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    assert main(["reproduce", "--only", "4.4", "--out", str(blocked / "sub")]) == 2
    assert "cannot write to output folder" in capsys.readouterr().err
    bad.write_text("id: [unclosed\n")
    assert main(["run", str(bad)]) == 2
    assert "malformed YAML" in capsys.readouterr().err
    bad.write_text("id: x\nrobot: pa10\npaths: {L: [1, 2\nlimits: table1\n")  # noticed on line 4, opened on 3
    assert main(["run", str(bad)]) == 2
    assert f"{bad}:4: malformed YAML (expected ',' or ']', but got ':'; parsing a flow sequence that began at " \
           "line 3)" in capsys.readouterr().err  # fmt: skip


def test_user_file_with_own_waypoints_runs(tmp_path, capsys):
    f = tmp_path / "mine.yaml"
    f.write_text("""
id: my-square
robot: pa10
initial_state: s4.1
limits: table1
paths:
  L: {waypoints: [[0, 0, 0], [0.04, 0, 0], [0.04, 0.04, 0], [0, 0.04, 0]], duration: 2.0, close: true}
  R: {mirror_of: L}
solver: {name: exact}
simulation: {duration: 2.0}
""")
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 0
    assert capsys.readouterr().out.startswith("my-square: tracked")
    s = json.loads((out / "summary.json").read_text())
    assert all(c["holds"] for c in s["my-square"]["claims"])  # inside every limit, feasible throughout
    assert max(s["my-square"]["max_position_error_m"].values()) < 1e-4


def test_interrupted_reproduce_writes_no_summary(tmp_path, monkeypatch):
    import ndso.report.reproduce as rp

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(rp, "run_experiments", boom)
    with pytest.raises(KeyboardInterrupt):
        rp.reproduce(tmp_path, only=["4.4"])
    assert not (tmp_path / "summary.json").exists()
    assert not any(p.name.startswith(".staging") for p in tmp_path.iterdir())
    assert os.listdir(tmp_path) == []


def test_animation_is_written(tmp_path):
    from PIL import Image

    from ndso.report.animate import animate

    exp = load_experiment("4.4")
    res = exp.run()
    seen = []
    out = animate(res, exp.task.system, str(tmp_path / "a.gif"), "4.4", frames=6,
                  progress=lambda i, n: seen.append((i, n)))  # fmt: skip
    with Image.open(out) as im:
        assert im.n_frames == 6
    assert seen == [(i, 6) for i in range(6)]  # one progress call per frame written
    assert oct(os.stat(out).st_mode & 0o777) != "0o600"
    assert main(["animate", str(tmp_path), "--out", str(tmp_path / "a.webm")]) == 2


def test_report_tables_parse_with_their_header_cell_count(reproduced):
    """Every row of every table in report.md has as many cells as its header (no '|' splits a cell),
    and report.html has no raw Markdown emphasis left."""
    import re

    out, _ = reproduced
    lines = (out / "report.md").read_text(encoding="utf-8").splitlines()
    split = re.compile(r"(?<!\\)\|")
    n_tables = 0
    for i, line in enumerate(lines):
        if line.startswith("|") and (i == 0 or not lines[i - 1].startswith("|")):
            n_tables += 1
            width = len(split.split(line.strip().strip("|")))
            j = i + 1
            while j < len(lines) and lines[j].startswith("|"):
                assert len(split.split(lines[j].strip().rstrip("|").lstrip("|"))) == width, lines[j]
                j += 1
    assert n_tables >= 10
    html_text = (out / "report.html").read_text(encoding="utf-8")
    assert "*Note" not in html_text and "<i>Note" in html_text


def test_run_label_joins_id_and_title_or_keeps_the_one_given():
    from ndso.report.reproduce import run_label

    assert run_label("4.2", "Number 47") == "4.2: Number 47"
    assert run_label("4.2", "") == "4.2"
    assert run_label("", "Number 47") == "Number 47"
