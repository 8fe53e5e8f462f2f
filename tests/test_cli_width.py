"""Every table the CLI prints fits a 100-column terminal, and what matters survives the fit.

Each verb runs through the real entry point on a real results store with rich's console at width 100 (what a
pipe without COLUMNS gets). Beyond the line length, the checks read the numbers back from the verb's own
``--json``: a table that kept its width by cutting an algorithm name or a TAGP value would fail them.
"""

from __future__ import annotations

import json

import pytest

from broadbench.cli import output
from broadbench.cli.main import run

WIDTH = 100
TRIALS = "2,24,25"
# Rust filters only (fast); lig has seven long parameter names, the hardest setting to fit.
BOARD = ["madgwick@xio", "mahony@xio", "lig", "strapdown", "triad"]


@pytest.fixture(autouse=True)
def width_100(monkeypatch):
    monkeypatch.setattr(output, "_DEFAULT_WIDTH", WIDTH)
    output.set_wide(False)
    output.console.width = WIDTH
    yield
    output.set_wide(False)


@pytest.fixture(scope="module")
def store(tmp_path_factory, data_dir):
    path = tmp_path_factory.mktemp("width") / "results.sqlite"
    argv = ["leaderboard", *BOARD, "--trials", TRIALS, "--bootstrap", "20", "--store", str(path), "--json"]
    assert run([*argv, "--data", str(data_dir)]) == 0
    return path


def _text(capsys, argv: list[str]) -> str:
    capsys.readouterr()
    assert run(argv) == 0, argv
    return capsys.readouterr().out


def _json(capsys, argv: list[str]):
    return json.loads(_text(capsys, [*argv, "--json"]))


def _assert_fits(text: str, argv: list[str], width: int = WIDTH) -> None:
    too_long = [line for line in text.splitlines() if len(line) > width]
    assert not too_long, f"{argv}: {len(too_long)} lines over {width} columns, e.g. {too_long[0]!r}"
    assert "…" not in text, f"{argv}: rich cut a cell to make it fit"
    # A table wider than the console is cropped at its right edge: the line keeps its length, its border goes.
    cropped = [line for line in text.splitlines() if line.strip()[:1] in LEFT and line.strip()[-1:] not in RIGHT]
    assert not cropped, f"{argv}: {len(cropped)} table lines cut at the right edge, e.g. {cropped[0]!r}"


LEFT, RIGHT = "┏┃┡│└", "┓┃┩│┘"


def test_spare_columns_give_way_to_a_narrow_terminal(capsys):
    columns = ["name", *(f"value {k}" for k in range(6)), output.Spare("extra a"), output.Spare("extra b")]
    rows = [["a-rather-long-name", *(f"{k * 1.111111:.5f}" for k in range(8))]]
    output.print_table("t", columns, rows, caption="c")
    text = capsys.readouterr().out
    _assert_fits(text, ["print_table"])
    table = text.split("--wide")[0]
    assert "value 5" in table and "extra a" in table and "extra b" not in table  # the rightmost spare went first ...
    assert "--wide adds extra b" in text  # ... and the caption names what went
    output.console.width = 400
    output.print_table("t", columns, rows, caption="c")
    roomy = capsys.readouterr().out
    assert "extra a" in roomy and "extra b" in roomy and "--wide adds" not in roomy


def test_leaderboard_fits_and_keeps_names_and_tagp(capsys, store, data_dir):
    argv = ["leaderboard", *BOARD, "--trials", TRIALS, "--bootstrap", "20", "--store", str(store)]
    argv += ["--data", str(data_dir)]
    text = _text(capsys, argv)
    _assert_fits(text, argv)
    entries = _json(capsys, argv)["entries"]
    assert len(entries) == len(BOARD)
    for e in entries:
        label = (
            e["algorithm"] if e["algorithm"] in ("lig", "strapdown", "triad") else f"{e['algorithm']}@{e['variant']}"
        )
        assert label in text
        for key in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg"):
            assert f"{e['tagp'][key]:.3f}" in text, (label, key)
    assert "σgyr=" in text  # lig's setting abbreviated ...
    wide = _text(capsys, [*argv, "--wide"])
    assert "sigma_gyr=" in wide and "ITOP total" in wide and "LOGO CV" in wide  # ... and whole with --wide
    assert max(map(len, wide.splitlines())) > WIDTH  # --wide really is wider (lig's full setting)


S, D = "{store}", "{data}"
B = ["--bootstrap", "20"]


@pytest.mark.parametrize(
    "argv",
    [
        ["search", "madgwick", "--variant", "xio", "--per-trial", "--trials", TRIALS, "--store", S, "--data", D, *B],
        ["search", "lig", "--grid", "c_a=0.5,0.755", "--trials", TRIALS, "--store", S, "--data", D, *B],
        ["results", "list", "--store", S],
        ["results", "show", "mahony", "--variant", "xio", "--per-trial", "--store", S, *B],
        ["compare", "madgwick@xio", "mahony@xio", "--trials", TRIALS, "--store", S, "--data", D],
        ["rank", "--pairs", "--store", S, *B],
        ["data", "list", "--data", D],
        ["data", "info", "24", "--data", D],
        ["data", "check", TRIALS, "--data", D],
        ["data", "stats", TRIALS, "--data", D],
        ["algorithms"],
        ["eval", "madgwick", "mahony", "lig", "--trials", TRIALS, "--data", D],
    ],
    ids=lambda argv: " ".join(argv[:2]),
)
def test_every_verb_fits(capsys, store, data_dir, argv):
    argv = [a.format(store=store, data=data_dir) for a in argv]
    text = _text(capsys, argv)
    _assert_fits(text, argv)
    if argv[0] == "algorithms":
        for a in _json(capsys, argv)["algorithms"]:
            # Other tests of this session register plugins named by long temporary paths: those fold.
            assert a["name"] in text or len(a["name"]) > output.FOLD_WIDTH, a["name"]
    if argv[:2] == ["data", "list"]:
        for t in _json(capsys, argv):
            assert t["name"] in text


def test_a_cell_too_long_for_any_fit_folds_instead_of_being_cut(capsys):
    path = "/tmp/some/rather/deep/folder/of/plugins/" + "x" * 80 + ".c"
    output.print_table("t", ["name", "kind", "dims"], [[path, "plugin", "9D"], ["madgwick", "rust", "9D"]])
    text = capsys.readouterr().out
    _assert_fits(text, ["print_table fold"])
    assert "madgwick" in text and "plugin" in text
    assert "".join(line.strip("│ ").split(" │")[0] for line in text.splitlines() if "x" in line).count("x") >= 80


def test_a_table_too_wide_for_any_fit_is_printed_in_parts_with_its_row_labels(capsys):
    columns = ["algorithm", "clean", *(f"sw{k:02d}" for k in range(16))]
    rows = [[f"algo-{j}", "1.234", *(f"{k + j / 10:.3f}" for k in range(16))] for j in range(3)]
    output.print_table("thresholds", columns, rows, caption="the caption", repeat=2)
    text = capsys.readouterr().out
    _assert_fits(text, ["print_table repeat"])
    n_parts = text.count("thresholds (part")
    assert n_parts >= 2
    assert all(text.count(f"sw{k:02d}") == 1 for k in range(16))  # every column once, in order ...
    assert text.index("sw03") < text.index("sw15")
    assert text.count("algo-2") == n_parts and text.count("the caption") == 1  # ... labels in every part
    output.print_table("thresholds", columns, rows, caption="the caption", repeat=0)
    assert "(part" not in capsys.readouterr().out  # with repeat 0 the table is printed whole


NARROW = 72


@pytest.mark.parametrize(
    "argv",
    [
        ["compare", "madgwick@xio", "lig", "--trials", TRIALS, "--store", S, "--data", D],
        ["results", "show", "lig", "--per-trial", "--store", S, *B],
        ["results", "list", "--store", S],
        ["leaderboard", *BOARD, "--trials", TRIALS, "--store", S, "--data", D, *B],
    ],
    ids=lambda argv: " ".join(argv[:2]),
)
def test_a_narrower_terminal_gets_the_tables_in_parts_never_cropped(capsys, store, data_dir, monkeypatch, argv):
    # The tables are made for 100 columns; in fewer, each still shows every cell, at worst in parts.
    monkeypatch.setattr(output, "_DEFAULT_WIDTH", NARROW)
    output.console.width = NARROW
    argv = [a.format(store=store, data=data_dir) for a in argv]
    text = _text(capsys, argv)
    _assert_fits(text, argv, NARROW)
    if argv[0] == "compare":
        assert "B's setting: best of all" in " ".join(text.split())  # the caption is whole, only wrapped
