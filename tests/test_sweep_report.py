"""The sweep summary's figures from stored rows (no cluster): units on the map's axes, a yes/no legend."""

import numpy as np
import pytest

from ndso.sweep import report as sweep_report
from ndso.sweep.store import METRIC_COLUMNS, RowStore


def _row(run_id: str, params: dict, seed, outcome: str) -> dict:
    """A stored row of outcome ``outcome`` ("error": the run raised), its metrics all 1e-4."""
    row = {"run_id": run_id, "params": params, "seed": seed, "wall_time_s": 0.1, "drift_rad": [1e-4], "flags": []}
    if outcome == "error":
        return row | {"status": "error", "error": "raised", "outcome": "error"}
    metrics = dict.fromkeys(METRIC_COLUMNS, 1e-4) | {"infeasible_steps": 0}
    return row | {"status": "ok", "error": None, "outcome": outcome} | metrics


def _rows(folder, grid_a, grid_b, outcome_of):
    store = RowStore(folder, "map-test", "h")
    k = 0
    for a in grid_a:
        for b in grid_b:
            store.add(_row(f"r{k:03d}", {"path_scale": a, "duration": b}, None, outcome_of(a, b)), 1)
            k += 1
    store.close()


@pytest.fixture
def drawn(tmp_path, monkeypatch):
    figures = {}
    real_save = sweep_report.save

    def keep(fig, path):
        figures[path.rsplit("/", 1)[-1]] = fig
        fig.canvas.draw()  # laid out as saved, so the texts below are the ones in the file
        return real_save(fig, path)

    monkeypatch.setattr(sweep_report, "save", keep)
    _rows(tmp_path, [0.5, 1.0, 2.0], [2.0, 4.0], lambda a, b: "error" if a == 2.0 and b == 2.0 else
          ("tracked" if a < 2.0 else "infeasible"))  # fmt: skip
    written = sweep_report.write_sweep_report(tmp_path)
    return written, figures


def test_the_map_has_units_on_both_axes_of_both_panels(drawn):
    written, figures = drawn
    assert written["map"] == "map.png"
    fig = figures["map.png"]
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == 2
    for ax in panels:  # the swept names in alphabetical order: duration across, path_scale up
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("duration T [s]", sweep_report.PARAM_LABELS["path_scale"])
        assert "[" in ax.get_ylabel()
    colorbars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(colorbars) == 1 and "[" in colorbars[0].get_ylabel()  # the drift's, with its unit


def test_the_yes_no_map_has_a_legend_of_its_categories_not_a_colour_bar(drawn):
    _, figures = drawn
    done = figures["map.png"].axes[0]
    labels = [t.get_text() for t in done.get_legend().get_texts()]
    assert labels == [label for _, label, _ in sweep_report.DONE_CATEGORIES]  # done, not done, raised: all present
    image = done.get_images()[0].get_array()
    # rows path_scale 0.5, 1, 2; columns duration 2, 4: the raised run is its own category,
    # the infeasible one "not done"
    assert image.shape == (3, 2) and image[2, 0] == 2 and image[2, 1] == 1 and (image[:2] == 0).all()


def _summary(folder, sweep_runs):
    _rows(folder, [0.5, 1.0, 2.0], [2.0, 4.0], lambda a, b: "error" if a == 2.0 and b == 2.0 else "tracked")
    store = RowStore(folder, "map-test", "h")
    store.set_meta("runs", str(sweep_runs))  # what run_sweep stores: the runs the sweep file defines
    store.close()
    sweep_report.write_sweep_report(folder)
    return (folder / "summary.md").read_text(), (folder / "summary.csv").read_text()


def test_a_partial_sweep_says_how_many_of_its_runs_did_not_run(tmp_path):
    # 6 of the sweep's 8 runs stored (--count 6): the summary read "6 runs: ... Failure rate 1/6"
    md, csv_text = _summary(tmp_path, 8)
    head = md.splitlines()
    assert head[2] == "6 of 8 runs: 1 error, 5 tracked; 2 not run (--count, or the sweep stopped early)"
    assert head[4].startswith("Failure rate over the 6 runs done (runs not in tracked / tracked-limits-active): "
                              "1/6 = 16.67 % (95 % Wilson interval ")  # fmt: skip
    assert head[4].endswith("); the 2 not run are not in it: the same sweep into this folder without --count "
                            "runs them")  # fmt: skip
    assert "sweep_runs,done,8,6" in csv_text and "sweep_runs,not run,8,2" in csv_text


def test_a_complete_sweep_reads_as_complete(tmp_path):
    md, csv_text = _summary(tmp_path, 6)
    head = md.splitlines()
    assert head[2] == "6 runs: 1 error, 5 tracked"
    assert head[4].startswith("Failure rate (runs not in tracked / tracked-limits-active): 1/6 = 16.67 %")
    assert "not run" not in md and "sweep_runs,not run,6,0" in csv_text


def _seeded_rows(outcome_of):
    """Rows of alpha × rho_p × seeds 100–104, as the store returns them; ``outcome_of(alpha, rho_p, seed)``."""
    rows = []
    for a in (2.0, 4.0):
        for b in (1.0, 10.0):
            for seed in range(100, 105):
                row = _row(f"a{a:g}-r{b:g}-s{seed}", {"alpha": a, "rho_p": b}, seed, outcome_of(a, b, seed))
                if row["status"] == "ok":
                    row["max_abs_drift_rad"] = 1e-4 * (1 + seed - 100)  # seed 104 drifts most: 5e-4 rad
                rows.append(row)
    return rows


def _first_seed_fails(a, b, seed):
    # seed 100 fails in every cell; in cell (alpha 4, rho_p 10) every run raised, in (4, 1) seed 101 raised
    if (a, b) == (4.0, 10.0):
        return "error"
    if (a, b, seed) == (4.0, 1.0, 101):
        return "error"
    return "not-tracked" if seed == 100 else "tracked"


def test_map_cells_pool_the_runs_of_a_cell():
    # the map wrote every row into its cell, so the last one stored won: one arbitrary seed per cell
    rows = _seeded_rows(_first_seed_fails)
    done, runs, drift = sweep_report.map_cells(rows, "alpha", "rho_p", [2.0, 4.0], [1.0, 10.0])
    assert runs.tolist() == [[5, 5], [5, 5]]  # [rho_p index][alpha index]
    assert done[0].tolist() == [4, 3] and done[1, 0] == 4 and np.isnan(done[1, 1])  # (4, 10): all raised
    assert drift[0].tolist() == [5e-4, 5e-4] and drift[1, 0] == 5e-4 and np.isnan(drift[1, 1])  # the worst


def test_the_map_of_several_runs_per_cell_shows_the_share_done_and_says_what_it_pools(tmp_path, monkeypatch):
    figures = {}
    real_save = sweep_report.save

    def keep(fig, path):
        figures[path.rsplit("/", 1)[-1]] = fig
        fig.canvas.draw()
        return real_save(fig, path)

    monkeypatch.setattr(sweep_report, "save", keep)
    store = RowStore(tmp_path, "seeded", "h")
    for row in _seeded_rows(_first_seed_fails):
        store.add(row, 1)
    store.close()
    sweep_report.write_sweep_report(tmp_path)
    fig = figures["map.png"]
    done, worst = (ax for ax in fig.axes if ax.get_label() != "<colorbar>")
    share = done.get_images()[0].get_array()
    assert share[0].tolist() == [0.8, 0.6] and share[1, 0] == 0.8 and share.mask[1, 1]  # all raised: no result
    assert sorted(t.get_text() for t in done.texts) == ["0 of 5, all raised", "3 of 5", "4 of 5", "4 of 5"]
    assert "share of each cell's runs (over seeds)" in done.get_title()
    assert worst.get_title() == "worst max |drift| of each cell's runs that finished"
    assert np.allclose(worst.get_images()[0].get_array()[0], np.log10(5e-4))
