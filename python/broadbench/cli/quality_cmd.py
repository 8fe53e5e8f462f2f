"""``broadbench data check`` and ``broadbench data stats``: data quality and Figure 4's statistics."""

from __future__ import annotations

from typing import Annotated

import typer

from broadbench import trials_note
from broadbench.cli import data_cmd
from broadbench.cli.options import DataOpt, JsonOpt, positive
from broadbench.cli.output import Wide, print_json, print_table
from broadbench.data import Dataset
from broadbench.quality import Limits, check_trials, dataset_stats

TrialsArg = Annotated[
    str | None, typer.Argument(help="selection: names, numbers, 24-31, globs, group:NAME (default all)")
]


def register(app: typer.Typer) -> None:
    """``data check`` and ``data stats`` join the ``data`` group, which ``app`` gets."""
    data_cmd.app.command("check")(check)
    data_cmd.app.command("stats")(stats)
    app.add_typer(data_cmd.app, name="data")


def _vec(v) -> str:
    return "/".join(f"{x:.2f}" for x in v)


def check(
    trials: TrialsArg = None,
    gyr_range: Annotated[
        float, typer.Option("--gyr-range", callback=positive, help="gyroscope range limit in °/s")
    ] = Limits.gyr_range_dps,
    spike_deg: Annotated[
        float,
        typer.Option(
            "--spike-deg", callback=positive, help="OMC step beyond the gyroscope's that counts as a spike, degrees"
        ),
    ] = Limits.spike_deg,
    data: DataOpt = None,
    json: JsonOpt = False,
) -> None:
    """Per trial: gyroscope clipping, repeated samples, OMC spikes, ground-truth gaps, rest bias and noise, verdict."""
    ds = Dataset.open(data)
    report = check_trials(ds.trials(trials), Limits(gyr_range_dps=gyr_range, spike_deg=spike_deg), ds.n_total)
    if json:
        print_json(report.as_dict())
        return
    rows = [
        [
            q.name,
            q.verdict.value,
            q.clipped_samples,
            f"{q.repeated['gyr'].repeated}/{q.repeated['acc'].repeated}",
            f"{q.repeated['mag'].effective_rate_hz:.0f}",
            q.omc_spikes,
            f"{q.gaps} ({q.motion_gaps})",
            q.longest_motion_gap_s,
            _vec(q.gyr_bias_dps),
            _vec(q.gyr_noise_dps),
            "; ".join(q.reasons) or "—",
        ]
        for q in report.trials
    ]
    counts = ", ".join(f"{n} {v}" for v, n in report.counts.items())
    print_table(
        "Data quality",
        [
            "trial",
            "verdict",
            "clipped",
            "repeats gyr/acc",
            Wide("mag rate [Hz]"),
            "OMC spikes",
            "gaps (in motion)",
            Wide("longest in motion [s]"),
            Wide("gyr bias [°/s]"),
            Wide("gyr noise [°/s]"),
            "findings",
        ],
        rows,
        caption=f"{counts} — {trials_note(len(report.trials), report.n_total)}",
    )


def stats(trials: TrialsArg = None, data: DataOpt = None, json: JsonOpt = False) -> None:
    """Per trial RMS and 99th percentile of the angular-rate norm and of |acc| − 9.81 during motion (Figure 4)."""
    ds = Dataset.open(data)
    report = dataset_stats(ds.trials(trials), ds.n_total)
    if json:
        print_json(report.as_dict())
        return
    rows = [[s.name, s.motion_s, s.gyr_rms_dps, s.gyr_p99_dps, s.acc_rms, s.acc_p99] for s in report.trials]
    footer = [
        [
            f"{g} (min–max)",
            "",
            f"{r['gyr_rms_dps'][0]:.0f}–{r['gyr_rms_dps'][1]:.0f}",
            f"{r['gyr_p99_dps'][0]:.0f}–{r['gyr_p99_dps'][1]:.0f}",
            f"{r['acc_rms'][0]:.2f}–{r['acc_rms'][1]:.2f}",
            f"{r['acc_p99'][0]:.1f}–{r['acc_p99'][1]:.1f}",
        ]
        for g, r in report.ranges().items()
    ]
    print_table(
        "Motion statistics (Figure 4)",
        ["trial", "motion [s]", "‖ω‖ RMS [°/s]", "‖ω‖ p99 [°/s]", "|acc|−9.81 RMS [m/s²]", "|acc|−9.81 p99 [m/s²]"],
        rows,
        footer_rows=footer,
        caption=f"ranges over {trials_note(len(report.trials), report.n_total)}",
    )
