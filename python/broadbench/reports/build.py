"""``build_report``: every figure and table of a results store, written to one folder with ``report.html``.

Nothing is re-evaluated: scores come from the store (:meth:`ResultsStore.load`), summaries from
:func:`broadbench.search.summarize` on those stored grids. Only Figure 4 reads trial files, because it
characterizes the data, not an algorithm.
"""

from __future__ import annotations

import io
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from functools import partial
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from broadbench import __version__, trials_note
from broadbench.atomic import atomic_dir, atomic_write
from broadbench.errors import BroadbenchError, DataError, SelectionError
from broadbench.reports import figures as F
from broadbench.reports import ranking
from broadbench.reports.html import FigureBlock, TrialErrors, render_html
from broadbench.reports.parallel import run_jobs
from broadbench.reports.results import AlgorithmResult, common_trial_count
from broadbench.reports.robustness import robustness_section
from broadbench.reports.style import Palette, figure_style
from broadbench.reports.tables import Table, group_table, leaderboard_table, trial_table
from broadbench.search.leaderboard import INCLUDE_SLOW_COMMAND, parse_target, slow_targets
from broadbench.search.robustness import load_sweeps
from broadbench.search.summary import N_BOOTSTRAP, format_setting

FORMATS = ("pdf", "svg", "png")
FIG9_MAX = 4
TRIAL_PAGES = 3  # the best algorithms by TAGP whose per-trial error plots report.html shows
TRIAL_PAGE_DPI = 72  # the plots' rasterized lines: screen resolution keeps ~30 trials × 3 plots light
TABLE_FORMATS = {"md": Table.to_markdown, "csv": Table.to_csv, "tex": Table.to_latex}


@dataclass
class Report:
    """What ``build_report`` wrote."""

    out_dir: Path
    html: Path
    algorithms: list[str]
    n_trials: int
    n_trials_total: int
    figures: dict[str, list[Path]] = field(default_factory=dict)
    tables: dict[str, list[Path]] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    trial_errors: dict[str, list[str]] = field(default_factory=dict)  # label → trials with an error plot

    def moved_to(self, out_dir: Path) -> Report:
        """The same report with its paths under ``out_dir`` (where its folder was renamed to)."""

        def move(p: Path) -> Path:
            return out_dir / p.relative_to(self.out_dir)

        return replace(
            self,
            out_dir=out_dir,
            html=move(self.html),
            figures={k: [move(p) for p in v] for k, v in self.figures.items()},
            tables={k: [move(p) for p in v] for k, v in self.tables.items()},
        )

    def to_json(self) -> dict:
        return {
            "out_dir": str(self.out_dir),
            "html": str(self.html),
            "algorithms": self.algorithms,
            "n_trials": self.n_trials,
            "n_trials_total": self.n_trials_total,
            "figures": {k: [str(p) for p in v] for k, v in self.figures.items()},
            "tables": {k: [str(p) for p in v] for k, v in self.tables.items()},
            "skipped": self.skipped,
            "trial_errors": self.trial_errors,
        }


def safe_name(label: str) -> str:
    """A label as a file name: ``mymodule:estimate`` → ``mymodule_estimate``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", label)


def load_results(
    store, algorithms: list[str] | None = None, *, seed: int = 0, n_bootstrap: int = N_BOOTSTRAP
) -> list[AlgorithmResult]:
    """The stored grid, its summary and metadata for each ``name`` or ``name@variant`` (default: everything
    stored), from the store alone; the TAGP setting as every verb chooses it
    (:func:`broadbench.search.tagp_setting` over all stored trials). ``seed`` and ``n_bootstrap`` as for
    ``broadbench search``, so the CI is the one it printed."""
    from broadbench.search import tagp_setting

    if algorithms:
        wanted = [parse_target(a) for a in algorithms]
    else:
        wanted = list(dict.fromkeys((e.algorithm, e.variant) for e in store.entries()))
        if not wanted:
            raise SelectionError(f"the results store {store.path} is empty", hint="run `broadbench search ALGO` first")
    results = []
    for name, variant in wanted:
        choice = tagp_setting(store, name, variant, search_missing=False, seed=seed, n_bootstrap=n_bootstrap)
        info = store.algorithm_info(choice.grid.algorithm, choice.grid.version)
        results.append(AlgorithmResult(choice.summary, choice.grid, info))
    return results


def _trial_hashes(store, results: list[AlgorithmResult]) -> list[tuple[str, str]]:
    pairs = set()
    for r in results:
        names = set(r.grid.trial_names) if r.grid is not None else set()
        version = r.summary.version
        pairs |= {
            (row["trial"], row["file_hash"])
            for row in store.rows(r.algorithm, r.variant)
            if row["trial"] in names and (not version or row["version"] == version)
        }
    return sorted(pairs)


def _dataset_stats(data, trial_names: list[str]) -> tuple[list, int]:
    from broadbench.data import Dataset
    from broadbench.quality import trial_stats

    ds = Dataset.open(data)
    present = {e.name for e in ds.present}
    return [trial_stats(ds.load(n)) for n in trial_names if n in present], ds.n_total


def write_tables(tables: list[Table], folder: Path) -> dict[str, list[Path]]:
    """Each table as Markdown, CSV and LaTeX in ``folder`` (atomically); stem → the paths written."""
    out: dict[str, list[Path]] = {}
    for t in tables:
        for suffix, render in TABLE_FORMATS.items():
            text = render(t)
            path = atomic_write(folder / f"{t.stem}.{suffix}", partial(Path.write_text, data=text, encoding="utf-8"))
            out.setdefault(t.stem, []).append(path)
    return out


def _save(fig: Figure, out: Path, stem: str, formats: tuple[str, ...]) -> tuple[list[Path], bytes]:
    paths = []
    with figure_style():
        for fmt in formats:
            path = out / f"{stem}.{fmt}"
            fig.savefig(path)
            paths.append(path)
        if "svg" in formats:
            return paths, (out / f"{stem}.svg").read_bytes()
        buf = io.BytesIO()
        fig.savefig(buf, format="svg")
    return paths, buf.getvalue()


def trial_error_pages(
    ranked: list[AlgorithmResult], data, palette: Palette, n: int = TRIAL_PAGES
) -> tuple[list[TrialErrors], list[tuple[list[str], Callable[[], list[FigureBlock]]]], str]:
    """Per-trial error plots (total, heading, inclination over time, motion shaded) of the ``n`` best of
    ``ranked`` at their TAGP setting: their pages (empty), one job per trial drawing the plot of each
    page's algorithm on it (with the pages' labels, in order), and a note for the page. The store keeps no
    time series, so each job loads its trial and runs the algorithms on it: no trial or error series is
    held here, and the runs share the drawing's processes. Needs the trial files: without them it returns
    only the note."""
    from broadbench.algorithms import get
    from broadbench.data import Dataset

    try:
        ds = Dataset.open(data)
    except BroadbenchError as e:
        return [], [], f"Per-trial error plots need the trial files: {e.one_line()}"
    algos = {}
    for r in ranked[:n]:
        try:
            # A name read from a store never compiles or loads a C plugin (load=False): it is plotted only
            # when this process already has it.
            algos[r.label] = get(r.algorithm, load=False)
        except BroadbenchError:
            continue
    present = {e.name for e in ds.present}
    chosen = [(r, set(r.grid.trial_names)) for r in ranked[:n] if r.grid is not None and r.label in algos]
    pages = {
        r.label: TrialErrors(r.algorithm, r.variant, r.label, format_setting(r.tagp_params), []) for r, _ in chosen
    }
    jobs: list[tuple[list[str], Callable[[], list[FigureBlock]]]] = []
    for name in sorted(set().union(*(names for _, names in chosen)) & present):
        entries = [(algos[r.label], r, palette[r.label], pages[r.label]) for r, names in chosen if name in names]
        jobs.append(([r.label for _, r, _, _ in entries], partial(_trial_figures, ds, name, entries)))
    if not jobs:
        return [], [], "Per-trial error plots: none of the reported trials is present in the dataset folder."
    shown = [p for p in pages.values() if any(p.label in labels for labels, _ in jobs)]
    return (
        shown,
        jobs,
        f"The {len(shown)} best algorithms by TAGP ({', '.join(p.label for p in shown)}), each at its TAGP "
        "setting on every reported trial present here; their leaderboard rows link to their plots.",
    )


def _trial_figures(ds, name: str, entries: list) -> list[FigureBlock]:
    """The error plot of each ``(algorithm, result, colour, page)`` on trial ``name``, loaded once for all."""
    from broadbench.metrics import error_angles

    trial = ds.load(name)
    blocks = []
    for algo, r, color, page in entries:
        variant, values = algo.resolve(r.variant, r.tagp_params)
        angles = error_angles(algo.estimate(trial, variant, **values), trial.opt_quat)
        blocks.append(_trial_figure(trial, angles, r, values, color, page))
    return blocks


def _trial_figure(trial, angles, r: AlgorithmResult, values: dict, color: str, page: TrialErrors) -> FigureBlock:
    fig = F.figure_trial_errors(trial, angles, r.label, values, color, six_d=bool(r.six_d))
    buf = io.BytesIO()
    with figure_style():
        fig.savefig(buf, format="svg", dpi=TRIAL_PAGE_DPI)
    return FigureBlock(
        f"{page.anchor}-{trial.name}",
        f"{r.label} on {trial.name}",
        "Error over time at the TAGP setting; shaded: motion phases, the only samples the RMSE counts.",
        buf.getvalue(),
        float(fig.get_size_inches()[0]),
    )


def _drawn(make: Callable[[], Figure], out: Path, stem: str, formats: tuple[str, ...]):
    fig = make()
    paths, svg = _save(fig, out, stem, formats)
    return paths, svg, float(fig.get_size_inches()[0])


def build_report_from_results(
    results: list[AlgorithmResult],
    out_dir: str | Path,
    *,
    data=None,
    trial_hashes: Sequence[tuple[str, str]] = (),
    command: str | None = None,
    source: str = "",
    formats: tuple[str, ...] = FORMATS,
    seed: int = 0,
    n_bootstrap: int = N_BOOTSTRAP,
    not_run: Sequence[str] = (),
    robustness=None,
    jobs: int | None = None,
) -> Report:
    """Writes figures (``figures/``), tables (``tables/``) and ``report.html`` for these results;
    ``seed``/``n_bootstrap`` draw the rank distribution from the same resamples as the TAGP CI;
    ``robustness`` (a :class:`~broadbench.search.robustness.RobustnessResult`) adds its section; the
    figures are drawn by ``jobs`` processes (default: one per core)."""
    if not results:
        raise SelectionError("no results to report", hint="run `broadbench search ALGO` first")
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise SelectionError(f"unknown figure format '{bad[0]}'", hint="use " + ", ".join(FORMATS))
    out = Path(out_dir)
    fig_dir, tab_dir = out / "figures", out / "tables"
    try:
        fig_dir.mkdir(parents=True, exist_ok=True)
        tab_dir.mkdir(parents=True, exist_ok=True)
        # A figure of an earlier run that this one does not draw must not linger beside the new ones.
        for folder, suffixes in ((fig_dir, FORMATS), (tab_dir, tuple(TABLE_FORMATS))):
            for old in folder.iterdir():
                if old.is_file() and old.suffix.lstrip(".") in suffixes:
                    old.unlink()
    except OSError as e:
        raise DataError(
            f"cannot create the report folder ({e.strerror})", where=str(out), hint="give another -o DIR"
        ) from None
    palette = Palette(r.label for r in results)
    n, total = common_trial_count(results)
    note = trials_note(n, total)
    report = Report(out, out / "report.html", [r.label for r in results], n, total)
    if not_run:
        report.skipped.append(
            f"Not run: {', '.join(not_run)} (slow pure-Python adapters, ~100× slower than the rest); "
            f"`{INCLUDE_SLOW_COMMAND}` adds them."
        )
    pending: list[tuple[str, str, str, Callable[[], Figure]]] = []

    def add(key: str, title: str, caption: str, make: Callable[[], Figure]) -> None:
        pending.append((key, title, caption, make))

    for r in results:
        k = len(r.param_names)
        key = "fig08_" + safe_name(r.label)
        if k == 0:
            if r.tagp_params:
                report.skipped.append(f"Figure 8 for {r.label}: only one stored setting, nothing to plot against.")
            continue
        if k == 1:
            add(
                key,
                f"Figure 8 — {r.label}: mean RMSE against {r.param_names[0]}",
                "Mean over trials of the total, heading and inclination RMSE for every stored setting; star: TAGP "
                "setting (total-error optimum), dots: the optimum of heading and inclination on their own.",
                partial(F.figure_parameter, r, palette),
            )
        elif k == 2:
            add(
                key,
                f"Figure 8 — {r.label}: mean total RMSE over {' × '.join(r.param_names)}",
                "Mean total RMSE over trials for every stored setting; colour saturates at twice the optimum; "
                "star: TAGP setting.",
                partial(F.figure_parameter, r, palette),
            )
        else:
            add(
                key,
                f"Figure 8 — {r.label}: best mean RMSE against each of its {k} parameters",
                "One panel per parameter: for each stored value, the smallest mean RMSE over trials among the "
                "stored settings with that value (the other parameters at their best); star: TAGP setting.",
                partial(F.figure_parameter, r, palette),
            )
    # Beyond four algorithms the group bars get too thin to read, and the two best are the pair to compare.
    ranked = sorted(results, key=lambda r: (r.six_d, np.nan_to_num(r.tagp[r.primary], nan=np.inf), r.label))
    shown, left_out = ranked[:FIG9_MAX], ranked[FIG9_MAX:]
    pair = (shown[0], shown[1]) if len(shown) >= 2 else None
    add(
        "fig09_groups",
        "Figure 9 — errors per group of trials",
        "Bars: mean RMSE of each group's present trials at the algorithm's TAGP setting; white dots: the same with "
        "every trial at its own optimal setting (ITOP-style)."
        + (f" Right: {pair[0].label} minus {pair[1].label} at their TAGP settings." if pair else "")
        + (
            f" The {len(shown)} best by TAGP are shown; left out: {', '.join(r.label for r in left_out)} "
            "(see the group table)."
            if left_out
            else ""
        ),
        partial(F.figure_groups, shown, palette, pair),
    )
    # Untunable baselines sit an order of magnitude above real filters and would flatten their bars;
    # they stay in the tables, and the caption names what was left out.
    tuned = [r for r in results if r.param_names]
    compared, baselines = (tuned, [r for r in results if not r.param_names]) if len(tuned) >= 2 else (results, [])
    scale_note = (
        (
            " Left out for scale (no parameters to tune; see the leaderboard): "
            + ", ".join(f"{r.label} {r.tagp[r.primary]:.2f}°" for r in baselines)
            + "."
        )
        if baselines
        else ""
    )
    add(
        "fig10_tagp",
        "Figure 10 — TAGP of every algorithm",
        "Mean RMSE over trials at each algorithm's TAGP setting: total, and its heading and inclination parts."
        + scale_note,
        partial(F.figure_tagp, compared, palette),
    )
    add(
        "generalization",
        "Generalization — TAGP against cross-validated TAGP",
        "TAGP is tuned on the trials it is scored on; cross-validated TAGP tunes on the other trials "
        "(or groups) and scores the held-out ones. Whiskers: bootstrap 95 % CI of TAGP over trials." + scale_note,
        partial(F.figure_generalization, compared, palette),
    )
    study = ranking.study_of(results, seed=seed, n_bootstrap=n_bootstrap)
    if study is not None and study.overall is not None:
        add(
            "ranking_cd",
            "Critical-difference diagram — which differences hold beyond chance",
            "Mean rank over trials of each algorithm's total RMSE at its TAGP setting (1 = best); a bar joins "
            f"algorithms whose pairwise differences are not significant (Wilcoxon signed-rank, Holm-corrected over "
            f"all pairs, α = {study.overall.alpha:g}).",
            partial(ranking.figure_critical_difference, study.overall, palette, total),
        )
        if study.overall.rank_counts is not None:
            add(
                "ranking_distribution",
                "Rank distribution — would the order hold on other trials?",
                "How often each algorithm takes each rank when the trials are resampled with replacement and every "
                "setting is re-tuned per resample (the resamples of the TAGP CI); line: 95 % rank interval.",
                partial(ranking.figure_rank_distribution, study.overall, palette, total),
            )
        if study.groups:
            add(
                "ranking_groups",
                "Mean rank per trial group",
                "Mean rank of each algorithm on the trials of each group of trials.json, at its overall TAGP "
                "setting; † marks groups too small for any pairwise difference to reach α.",
                partial(ranking.figure_group_ranks, study),
            )
    trial_names = sorted({t for r in results if r.grid is not None for t in r.grid.trial_names})
    try:
        stats, n_total = _dataset_stats(data, trial_names)
    except BroadbenchError as e:
        report.skipped.append(f"Figure 4 (dataset characterization) needs the trial files: {e.one_line()}")
    else:
        if stats:
            add(
                "fig04_dataset",
                "Figure 4 — motion characteristics of the trials",
                "RMS over the motion phases of the angular-rate norm and of |acc| − 9.81 m/s², per trial.",
                partial(F.figure_dataset, stats, n_total),
            )
        else:
            report.skipped.append("Figure 4: none of the reported trials is present in the dataset folder.")
    trial_errors, trial_jobs, trial_errors_note = trial_error_pages(ranked, data, palette)
    drawn = run_jobs(
        [partial(_drawn, make, fig_dir, key, formats) for key, _, _, make in pending] + [job for _, job in trial_jobs],
        jobs,
    )
    blocks: list[FigureBlock] = []
    for (key, title, caption, _), (paths, svg, width) in zip(pending, drawn[: len(pending)], strict=True):
        report.figures[key] = paths
        blocks.append(FigureBlock(key, title, f"{caption} {note[0].upper()}{note[1:]}.", svg, width))
    pages = {page.label: page for page in trial_errors}
    for (labels, _), trial_blocks in zip(trial_jobs, drawn[len(pending) :], strict=True):
        for label, block in zip(labels, trial_blocks, strict=True):
            pages[label].figures.append(block)
    report.trial_errors = {e.label: [f.key.removeprefix(f"{e.anchor}-") for f in e.figures] for e in trial_errors}
    if not trial_errors:
        report.skipped.append(trial_errors_note)
    tables = [leaderboard_table(results, study.overall if study else None), group_table(results), trial_table(results)]
    if study is not None and study.overall is not None:
        tables.append(ranking.rank_table(study.overall, total, "Ranking statistics"))
        if study.six_d is not None:
            tables.append(ranking.rank_table(study.six_d, total, "Ranking statistics of the 6D variants (inclination)"))
        if study.groups:
            tables.append(ranking.group_rank_table(study))
    report.tables.update(write_tables(tables, tab_dir))
    sections = [robustness_section(robustness, report, palette, formats)] if robustness is not None else []
    provenance = [
        ("broadbench", __version__),
        ("created", datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")),
        ("command", command or "— (library call)"),
        ("results", source or "—"),
        ("trials", note),
        (
            "algorithms",
            "; ".join(
                f"{r.label} (version {r.summary.version or '—'}, {r.summary.n_settings} settings; TAGP setting: "
                f"{r.summary.tagp_source.get('description', '—')})"
                for r in results
            ),
        ),
    ]
    report.html.write_text(
        render_html(
            title="broadbench report",
            caveat=f"All aggregates are means over {note}.",
            provenance=provenance,
            leaderboard=tables[0],
            figures=blocks,
            tables=tables[1:],
            hashes=list(trial_hashes),
            skipped=[s for s in report.skipped if s != trial_errors_note],  # shown in its own section
            trial_errors=trial_errors,
            trial_errors_note=trial_errors_note,
            sections=sections,
        ),
        encoding="utf-8",
    )
    return report


def build_report(
    store,
    algorithms: list[str] | None,
    out_dir: str | Path,
    *,
    data=None,
    command: str | None = None,
    formats: tuple[str, ...] = FORMATS,
    seed: int = 0,
    n_bootstrap: int = N_BOOTSTRAP,
    jobs: int | None = None,
) -> Report:
    """The report of a results store (a :class:`~broadbench.store.ResultsStore` or its path); ``jobs``
    processes draw its figures (default: one per core)."""
    from broadbench.store import ResultsStore

    if not isinstance(store, ResultsStore):
        path = Path(store)
        if not path.is_file():
            raise DataError(
                "results store not found",
                where=str(path),
                hint="run `broadbench search ALGO` first, or give --store PATH",
            )
        store = ResultsStore(path, read_only=True)
    results = load_results(store, algorithms, seed=seed, n_bootstrap=n_bootstrap)
    stored = {r.algorithm for r in results}
    not_run = [] if algorithms else [name for name in slow_targets() if name not in stored]
    sweeps = load_sweeps(store, {(r.algorithm, r.variant): r.tagp_params for r in results})
    # Built beside out_dir and swapped in whole: a run killed or failing half-way leaves the last report as it was.
    with atomic_dir(out_dir, marker="report.html", what="report") as tmp:
        report = build_report_from_results(
            results,
            tmp,
            data=data,
            not_run=not_run,
            trial_hashes=_trial_hashes(store, results),
            command=command,
            source=str(store.path),
            formats=formats,
            seed=seed,
            n_bootstrap=n_bootstrap,
            robustness=sweeps,
            jobs=jobs,
        )
    return report.moved_to(Path(out_dir))
