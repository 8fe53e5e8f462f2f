"""The default leaderboard leaves the slow pure-Python adapters out (a first run of minutes, not of ten),
says so in its table, JSON and report, and names the option that adds them."""

from __future__ import annotations

from broadbench.algorithms import get
from broadbench.reports import build_report
from broadbench.search import leaderboard as lb
from broadbench.store import ResultsStore


def test_slow_adapters_join_only_when_asked():
    slow = lb.slow_targets()
    assert slow, "the dev install has the pure-Python ahrs filters"
    assert all(get(n).slow for n in slow)
    assert not set(slow) & set(lb.default_targets())
    assert set(slow) <= set(lb.default_targets(include_slow=True))
    assert {"madgwick", "mahony", "lig", "guo", "vqf"} <= set(lb.default_targets())


def test_leaderboard_and_report_name_what_was_not_run(small, tmp_path, monkeypatch):
    # Two quick baselines stand in for the default targets; what is left out is still the real slow list.
    monkeypatch.setattr(lb, "default_targets", lambda include_slow=False: ["triad", "strapdown"])
    store = ResultsStore(tmp_path / "r.sqlite")
    trials = small.trials("02")
    board = lb.leaderboard(trials, store=store, n_bootstrap=10, groups=small.groups)
    assert board.not_run == lb.slow_targets()
    doc = board.to_json()["not_run"]
    assert doc == {"algorithms": lb.slow_targets(), "command": lb.INCLUDE_SLOW_COMMAND}
    assert (
        lb.leaderboard(trials, ["triad"], store=store, n_bootstrap=10).not_run == []
    )  # named targets: nothing left out
    report = build_report(store, None, tmp_path / "report", data=small.root, formats=("svg",))
    assert any(s.startswith("Not run: ") and lb.INCLUDE_SLOW_COMMAND in s for s in report.skipped)
    assert lb.INCLUDE_SLOW_COMMAND in report.html.read_text(encoding="utf-8")
