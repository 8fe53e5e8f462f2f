"""``build_report`` and the CLI on a real results store (the engine's search of a one-parameter plugin
and the two baselines on three trials): every file is written and valid, the numbers are the
engine's summary to full precision (reports never recompute), and report.html is self-contained."""

from __future__ import annotations

import base64
import csv
import json
from html import escape as html_escape
from html.parser import HTMLParser

import numpy as np
import pytest

from broadbench.cli.main import run
from broadbench.evaluation import evaluate_algorithm
from broadbench.reports import build_report
from broadbench.search import summary_from_store
from reports_support import STORE_TRIALS, fill_store

MAGIC = {"pdf": b"%PDF", "png": b"\x89PNG", "svg": b"<?xml"}


@pytest.fixture(scope="module")
def store(tmp_path_factory, env_data):
    return fill_store(tmp_path_factory.mktemp("store") / "results.sqlite", env_data)


@pytest.fixture(scope="module")
def report(store, tmp_path_factory, env_data):
    return build_report(
        store, None, tmp_path_factory.mktemp("report"), data=env_data.root, command="broadbench report -o x"
    )


def test_every_figure_and_table_is_written_in_every_format(report):
    assert set(report.figures) == {
        "fig08_madgwick_xio",
        "fig08_mahony_xio",
        "fig09_groups",
        "fig10_tagp",
        "generalization",
        "fig04_dataset",
        "ranking_cd",
        "ranking_distribution",
        "ranking_groups",
    }
    for paths in report.figures.values():
        assert sorted(p.suffix for p in paths) == [".pdf", ".png", ".svg"]
        for p in paths:
            assert p.read_bytes()[:5].startswith(MAGIC[p.suffix[1:]])
    assert set(report.tables) == {"leaderboard", "groups", "trials", "ranking", "ranking_groups"}
    for paths in report.tables.values():
        assert sorted(p.suffix for p in paths) == [".csv", ".md", ".tex"]
    # Baselines have no parameter: no Figure 8 for them, and nothing to apologise for either.
    # Only the slow adapters the store does not hold are named (the dev install has them).
    assert [s for s in report.skipped if not s.startswith("Not run: ")] == []
    assert report.algorithms == ["madgwick@xio", "mahony@xio", "strapdown", "triad"]  # the store's order
    assert (report.n_trials, report.n_trials_total) == (3, 39)


def test_report_numbers_are_the_engines_summary(report, store):
    with open(report.out_dir / "tables" / "leaderboard.csv", newline="", encoding="utf-8") as f:
        rows = {r["algorithm"]: r for r in csv.DictReader(f)}
    for name in ("madgwick", "mahony", "triad", "strapdown"):
        summary = summary_from_store(store, name).to_json()
        row = rows[name]
        assert float(row["TAGP total [°]"]) == summary["tagp"]["total_rmse_deg"]
        assert float(row["TAGP heading [°]"]) == summary["tagp"]["heading_rmse_deg"]
        assert float(row["ITOP total [°]"]) == summary["itop"]["total_rmse_deg"]
        assert float(row["CV TAGP LOTO [°]"]) == summary["cv"]["loto_total_rmse_deg"]
        assert [float(row["TAGP 95 % CI [°] lo"]), float(row["TAGP 95 % CI [°] hi"])] == summary["ci95_total_rmse_deg"]
    assert rows["madgwick"]["TAGP setting"] == "beta={:g}".format(
        summary_from_store(store, "madgwick").tagp["params"]["beta"]
    )
    kp_ki = summary_from_store(store, "mahony").tagp["params"]
    assert rows["mahony"]["TAGP setting"] == f"Kp={kp_ki['Kp']:g}, Ki={kp_ki['Ki']:g}"


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs: list[tuple[str, str, str]] = []
        self.imgs: list[str] = []
        self.tags: set[str] = set()

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        for k, v in attrs:
            if k in ("src", "href", "srcset", "action", "data"):
                self.refs.append((tag, k, v or ""))
            if tag == "img" and k == "src":
                self.imgs.append(v)


def test_report_html_is_self_contained_with_provenance(report, env_data):
    text = report.html.read_text(encoding="utf-8")
    parser = _Collect()
    parser.feed(text)
    # The paper's figures, and the per-trial error plots of the best three algorithms (every trial is present).
    names = sorted(t.name for t in env_data.trials(STORE_TRIALS))
    assert len(report.trial_errors) == 3 and all(v == names for v in report.trial_errors.values())
    assert len(parser.imgs) == len(report.figures) + 3 * len(names)
    assert all(ref[2].startswith(("data:", "#")) for ref in parser.refs), parser.refs  # nothing to fetch
    assert "script" not in parser.tags and "link" not in parser.tags
    for src in parser.imgs:
        svg = base64.b64decode(src.split(",", 1)[1])
        assert svg.startswith(b"<?xml") and b"<svg" in svg[:1000]
    assert "3 of 39 trials" in text
    assert "broadbench report -o x" in text  # the command line
    from broadbench import __version__

    assert __version__ in text
    for trial in env_data.trials(STORE_TRIALS):
        assert trial.file_hash in text  # hashes of exactly the files the numbers came from


def test_cli_report_json(store, tmp_path, capsys):
    out = tmp_path / "r"
    rc = run(
        ["report", "--store", str(store.path), "-o", str(out), "-a", "triad,strapdown", "--formats", "svg", "--json"]
    )
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["algorithms"] == ["triad", "strapdown"]
    assert doc["n_trials"] == 3 and doc["n_trials_total"] == 39
    assert all(p.endswith(".svg") for paths in doc["figures"].values() for p in paths)
    assert (out / "report.html").is_file()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["report", "--store", "{tmp}/none.sqlite", "-o", "{tmp}/r"], "results store not found"),
        (
            ["report", "--store", "{store}", "-o", "{tmp}/r", "-a", "madgwick_nope"],
            "no stored results for algorithm 'madgwick_nope'",
        ),
        (["report", "--store", "{store}", "-o", "{tmp}/r", "--formats", "gif"], "unknown figure format 'gif'"),
        (["plot", "trial", "02", "triad", "-o", "{tmp}/x.gif"], "unknown figure format '.gif'"),
        (["plot", "trial", "02", "triad", "-p", "beta=0.1"], "has no parameter 'beta'"),
        (["plot", "trial", "02,16", "triad"], "selects 2 trials"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(argv, message, store, tmp_path, capsys):
    argv = [a.format(tmp=tmp_path, store=store.path) for a in argv]
    assert run(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.startswith("error:") and "\n" not in err


def test_cli_plot_trial_writes_the_figure_and_the_kernels_rmse(tmp_path, capsys, env_data):
    path = tmp_path / "t.svg"
    assert run(["plot", "trial", "02", "triad", "-o", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    expected = evaluate_algorithm(env_data.trials("02"), "triad").mean.as_dict()
    assert doc["rmse"] == expected and doc["trial"] == "02_undisturbed_slow_rotation_B"
    assert path.read_bytes().startswith(b"<?xml")


def test_a_six_d_algorithm_is_tuned_on_inclination(tmp_path, small):
    """Stored cells of vqf's 6D variant whose total error (arbitrary start heading) favours another
    setting than the inclination: the report takes the inclination optimum and hides total/heading."""
    from broadbench.algorithms import get
    from broadbench.reports import load_results
    from broadbench.store import Cell, ResultsStore

    store = ResultsStore(tmp_path / "six.sqlite")
    trials = small.trials(STORE_TRIALS)
    store.record_dataset(trials, small.groups, small.n_total)
    version = get("vqf").version
    cells = []
    for tau, incl, total in ((1.0, 3.0, 50.0), (2.0, 2.0, 70.0), (4.0, 2.5, 40.0)):
        for k, t in enumerate(trials):
            cells.append(
                Cell(
                    "vqf",
                    "6D",
                    version,
                    {"tauAcc": tau, "tauMag": 9.0},
                    t.name,
                    t.file_hash,
                    (total + k, total - 1 + k, incl + 0.1 * k),
                    "ok",
                )
            )
    store.put(cells)
    (r,) = load_results(store, ["vqf@6D"])
    assert r.six_d and r.label == "vqf@6D"
    assert r.tagp_params == {"tauAcc": 2.0, "tauMag": 9.0}  # not 4.0, the total-error optimum
    assert r.tagp.inclination == pytest.approx(2.1)
    assert np.isnan(r.tagp.total) and np.isnan(r.tagp.heading)


def test_readme_reports_example_runs(store, tmp_path, monkeypatch):
    """The Python example of docs/reports.md, run as written in a folder holding the store."""
    import re
    import sqlite3

    from docs_support import DOCS, markdown_section

    page = DOCS / "reports.md"
    code = re.search(r"```python\n(.*?)```", markdown_section(page, "Reports"), re.S).group(1)
    with sqlite3.connect(store.path) as src, sqlite3.connect(tmp_path / "broadbench-results.sqlite") as dst:
        src.backup(dst)  # a file copy could miss what still sits in the WAL
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, str(page), "exec"), namespace)
    assert (tmp_path / "report" / "report.html").is_file()
    assert (tmp_path / "tagp.pdf").read_bytes().startswith(b"%PDF")
    assert namespace["report"].algorithms == [r.label for r in namespace["results"]]


def test_cli_plot_trial_accepts_algo_at_variant(tmp_path, capsys):
    path = tmp_path / "v.png"
    assert run(["plot", "trial", "02", "vqf@9D", "-o", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["algorithm"], doc["variant"]) == ("vqf", "9D") and path.read_bytes().startswith(b"\x89PNG")


def test_report_ci_follows_seed_and_resamples_like_search(store):
    from broadbench.reports import load_results

    (r,) = load_results(store, ["madgwick@xio"], seed=3, n_bootstrap=50)
    expected = summary_from_store(store, "madgwick", "xio", seed=3, n_bootstrap=50).to_json()["ci95_total_rmse_deg"]
    assert list(r.ci95) == expected
    (default,) = load_results(store, ["madgwick"])
    assert list(default.ci95) == summary_from_store(store, "madgwick").to_json()["ci95_total_rmse_deg"]


def test_plot_trial_24_reports_the_published_rmse(tmp_path, capsys, data_dir):
    """`broadbench plot trial 24 madgwick --param beta=0.12`: the RMSE it reports is the published one for
    trial 24 at the paper's TAGP setting (reference file; 1e-6° covers float formatting, the kernels agree
    to 1e-9°)."""
    path = tmp_path / "t24.png"
    assert run(["plot", "trial", "24", "madgwick", "--param", "beta=0.12", "-o", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    ref = json.loads((data_dir / "reference" / "results_madgwick_average_rmse.json").read_text())
    published = ref["trials"]["24_disturbed_tapping_A"]["tagp_parameters"]
    for key, value in published.items():
        assert doc["rmse"][key] == pytest.approx(value, abs=1e-6)
    assert path.read_bytes().startswith(b"\x89PNG")


def test_figure_9_shows_the_four_best_and_compares_the_best_two(tmp_path):
    from broadbench.reports import build_report_from_results
    from reports_support import bowl_grid, result_of, synthetic_results

    extra = [
        bowl_grid(f"plugin{k}", {"gain": [0.5, 1.0, 2.0]}, {"gain": 1.0}, scale=s, seed=5 + k)
        for k, s in enumerate((0.2, 5.0))
    ]
    results = synthetic_results() + [result_of(g) for g in extra]
    ranked = sorted(results, key=lambda r: r.tagp.total)
    report = build_report_from_results(results, tmp_path / "r", formats=("svg",))
    html = report.html.read_text(encoding="utf-8")
    assert f"Right: {ranked[0].label} minus {ranked[1].label}" in html
    assert f"left out: {ranked[4].label}" in html
    assert any("Figure 4" in s for s in report.skipped)  # synthetic trials have no files: said, not dropped
    assert report.trial_errors == {}  # nor the per-trial error plots, and the page's section says so
    (note,) = [s for s in report.skipped if s.startswith("Per-trial error plots")]
    assert html_escape(note) in html.split('id="per-trial"')[1]


def test_a_second_report_into_the_same_folder_leaves_no_stale_figure(store, tmp_path, env_data):
    first = build_report(store, None, tmp_path, data=env_data.root, formats=("svg",))
    assert (tmp_path / "figures" / "fig08_mahony_xio.svg").is_file()
    second = build_report(store, ["triad", "strapdown"], tmp_path, data=env_data.root, formats=("svg",))
    on_disk = {p.name for p in (tmp_path / "figures").iterdir()}
    assert on_disk == {p.name for paths in second.figures.values() for p in paths}
    assert "fig08_mahony_xio.svg" not in on_disk and first.html == second.html


def test_cli_plot_trial_at_the_stored_tagp_setting(store, tmp_path, capsys):
    tagp = summary_from_store(store, "mahony", "xio").tagp["params"]
    assert (
        run(["plot", "trial", "02", "mahony@xio", "--store", str(store.path), "-o", str(tmp_path / "a.png"), "--json"])
        == 0
    )
    assert json.loads(capsys.readouterr().out)["params"] == tagp
    assert (
        run(
            [
                "plot",
                "trial",
                "02",
                "mahony@xio",
                "--store",
                str(store.path),
                "-p",
                "Ki=0",
                "-o",
                str(tmp_path / "b.png"),
                "--json",
            ]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["params"] == {**tagp, "Ki": 0.0}


def test_figure_10_leaves_untunable_baselines_out_and_says_so(tmp_path):
    from broadbench.reports import build_report_from_results
    from reports_support import synthetic_results

    results = synthetic_results()  # madgwick (1 parameter), mahony (2), triad (none)
    report = build_report_from_results(results, tmp_path / "r", formats=("svg",))
    svg = (tmp_path / "r" / "figures" / "fig10_tagp.svg").read_text()
    assert "madgwick" in svg and "mahony" in svg and "triad" not in svg
    triad = next(r for r in results if r.label == "triad")
    assert (
        f"Left out for scale (no parameters to tune; see the leaderboard): triad {triad.tagp.total:.2f}°"
        in report.html.read_text(encoding="utf-8")
    )
