"""``broadbench data``: list, info and fetch the dataset."""

from __future__ import annotations

from enum import Enum
from typing import Annotated

import typer

from broadbench import trials_note
from broadbench.cli.options import DataOpt, JsonOpt, TrialsOpt
from broadbench.cli.output import console, err_console, print_json, print_table
from broadbench.data import Dataset, resolve_data_dir

app = typer.Typer(help="The BROAD dataset: list, inspect, download and check.", no_args_is_help=True)


def _entry_summary(ds: Dataset, entry) -> dict:
    out = {
        "name": entry.name,
        "present": entry.present,
        "groups": list(entry.groups),
        "description": entry.description,
        "formats": sorted(entry.files),
        "duration_s": None,
        "motion_s": None,
    }
    if entry.present:
        t = ds.load(entry)
        out.update(
            duration_s=round(t.duration_s, 3),
            motion_s=round(t.motion_s, 3),
            n_samples=t.n_samples,
            rate_hz=t.rate,
            path=str(entry.path()),
        )
    return out


@app.command("list")
def list_(data: DataOpt = None, trials: TrialsOpt = None, json: JsonOpt = False) -> None:
    """List all trials of trials.json: present or missing, groups, duration, motion duration."""
    ds = Dataset.open(data)
    rows = [_entry_summary(ds, e) for e in ds.select(trials)]
    if json:
        print_json([{k: r[k] for k in ("name", "present", "groups", "duration_s", "motion_s")} for r in rows])
        return
    n_present = sum(r["present"] for r in rows)
    print_table(
        f"BROAD trials in {ds.root}",
        ["trial", "present", "formats", "duration [s]", "motion [s]", "groups"],
        [
            [
                r["name"],
                "yes" if r["present"] else "missing",
                ",".join(r["formats"]) or "—",
                r["duration_s"] if r["duration_s"] is not None else float("nan"),
                r["motion_s"] if r["motion_s"] is not None else float("nan"),
                " ".join(g for g in r["groups"] if g != "all_trials"),
            ]
            for r in rows
        ],
        caption=f"{n_present} present: {trials_note(n_present, ds.n_total)}",
    )


@app.command("info")
def info(
    trial: Annotated[str, typer.Argument(help="trial name or number")], data: DataOpt = None, json: JsonOpt = False
) -> None:
    """Details of one trial."""
    ds = Dataset.open(data)
    entries = ds.select(trial)
    summaries = [_entry_summary(ds, e) for e in entries]
    if json:
        print_json(summaries[0] if len(summaries) == 1 else summaries)
        return
    for s in summaries:
        console.print(f"[bold]{s['name']}[/bold]  {s['description']}")
        console.print(f"  groups:   {', '.join(s['groups'])}")
        if s["present"]:
            console.print(f"  file:     {s['path']}")
            console.print(f"  samples:  {s['n_samples']} at {s['rate_hz']:.4f} Hz")
            console.print(f"  duration: {s['duration_s']:.1f} s, motion {s['motion_s']:.1f} s")
        else:
            console.print("  missing here — `broadbench data fetch` downloads it")


class _Format(str, Enum):
    hdf5 = "hdf5"
    mat = "mat"
    both = "both"


@app.command("fetch")
def fetch_(
    data: DataOpt = None,
    format: Annotated[_Format, typer.Option("--format", help="which copy of each trial to download")] = _Format.hdf5,
    trials: TrialsOpt = None,
    base_url: Annotated[
        str | None, typer.Option("--base-url", help="mirror of the BROAD repository (raw files)")
    ] = None,
    json: JsonOpt = False,
) -> None:
    """Download BROAD (trials.json + trial files), verifying each file's git blob SHA-1; resumable."""
    from rich.progress import BarColumn, DownloadColumn, Progress, TaskID, TimeRemainingColumn, TransferSpeedColumn

    from broadbench.data.fetch import fetch

    dest = resolve_data_dir(data)
    formats = ("hdf5", "mat") if format is _Format.both else (format.value,)
    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        DownloadColumn(),
        TransferSpeedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        disable=json,
        transient=False,
    ) as bar:
        tasks: dict[str, TaskID] = {}

        def progress(path: str, n: int, size: int | None) -> None:
            if path not in tasks:
                tasks[path] = bar.add_task(path.split("/")[-1][:40], total=size)
            bar.advance(tasks[path], n)

        names = None
        if trials:
            fetch(dest, formats=formats, trials=set(), base_url=base_url, progress=progress)  # trials.json only
            names = {e.name for e in Dataset.open(dest).select(trials)}
        report = fetch(dest, formats=formats, trials=names, base_url=base_url, progress=progress)
    if json:
        print_json(report.to_json())
    else:
        console.print(
            f"{dest}: {len(report.downloaded)} downloaded, {len(report.already_present)} already present "
            f"and verified, {len(report.failed)} failed"
        )
        for reason in report.failed.values():
            err_console.print(f"[red]failed:[/red] {reason}", highlight=False)
    if not report.ok:
        raise typer.Exit(2)


@app.command("verify")
def verify(data: DataOpt = None, json: JsonOpt = False) -> None:
    """Check every dataset file present against the published git blob SHA-1s."""
    from broadbench.data.fetch import verify_folder

    root = resolve_data_dir(data)
    status = verify_folder(root)
    if json:
        print_json(status)
    else:
        print_table(
            f"integrity of {root}",
            ["file", "status"],
            sorted(status.items()),
            caption=f"{sum(v == 'ok' for v in status.values())} of {len(status)} files verified",
        )
    if any(v != "ok" for v in status.values()):
        raise typer.Exit(2)
