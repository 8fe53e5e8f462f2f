"""``broadbench prep``: build your own benchmark from raw IMU and OMC recordings.

Typical flow: ``prep sync`` an alignment recording (-o synced.hdf5), ``prep align`` it (-o
alignment.json), then ``prep build`` a configuration whose trials use that alignment.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from broadbench.cli.options import JsonOpt, non_negative, positive
from broadbench.cli.output import console, print_json, print_table
from broadbench.frames import quat_to_rotvec

# broadbench.prep pulls in scipy.signal/optimize, slow to import; every CLI verb would pay for it at start-up,
# so each prep verb imports what it runs.

app = typer.Typer(
    help="Build your own benchmark: synchronize, align, annotate and write BROAD-format trials.", no_args_is_help=True
)

OutOpt = Annotated[Path | None, typer.Option("--out", "-o", help="write the result to this file")]


def register(app_: typer.Typer) -> None:
    app_.add_typer(app, name="prep")


@app.command("sync")
def sync_cmd(
    imu: Annotated[
        Path, typer.Argument(help="raw IMU recording (.hdf5/.mat/.npz: imu_gyr, imu_acc, imu_mag, sampling_rate)")
    ],
    omc: Annotated[Path, typer.Argument(help="raw OMC recording (.hdf5/.mat/.npz: opt_quat, opt_pos, sampling_rate)")],
    out: OutOpt = None,
    json: JsonOpt = False,
) -> None:
    """Time offset and clock drift of the OMC against the IMU (paper Appendix B).

    Sign convention: OMC sample j was taken at IMU time offset_s + scale·j/omc_rate; offset_s > 0
    means the OMC started later, drift_ppm = (scale − 1)·10⁶. With -o, writes the IMU data with the
    OMC data resampled to its times (BROAD format, not yet aligned) for `prep align`.
    """
    from broadbench.prep.build import sync_files

    synced = sync_files(imu, omc, out)
    d = synced.sync.as_dict() | {"output": str(out) if out else None}
    if json:
        print_json(d)
        return
    r = synced.sync
    print_table(
        "Time synchronization",
        ["quantity", "value"],
        [
            ["offset [s]", f"{r.offset_s:.6f}"],
            ["drift [ppm]", f"{r.drift_ppm:.2f}"],
            ["scale", f"{r.scale:.9f}"],
            ["coarse offset [s]", f"{r.coarse_offset_s:.3f}"],
            ["RMSE of rate norms [°/s]", f"{r.rmse_dps:.3f}"],
            ["IMU samples used", str(r.n_used)],
        ],
        caption=f"written to {out}" if out else None,
    )


def _angle_deg(q) -> float:
    return float(np.degrees(np.linalg.norm(quat_to_rotvec(np.asarray(q)))))


@app.command("align")
def align_cmd(
    synced: Annotated[Path, typer.Argument(help="synchronized recording written by `prep sync -o`")],
    lever_arm: Annotated[
        bool,
        typer.Option(
            "--lever-arm", help="also fit the IMU's offset from the body origin and a small lag (fast motion)"
        ),
    ] = False,
    out: OutOpt = None,
    json: JsonOpt = False,
) -> None:
    """Sensor↔marker-body and earth↔OMC rotations, biases and g (paper Appendix C).

    Conventions (w first): q_sensor_body maps sensor to body coordinates, q_earth_omc maps OMC to
    ENU coordinates; ground truth = q_earth_omc ⊗ opt_quat ⊗ q_sensor_body (sensor-to-ENU).
    Biases are in sensor coordinates (gyr_bias rad/s, acc_bias m/s²), subtracted from the
    measurements. With -o, writes the result as JSON for `prep build`.
    """
    from broadbench.prep.build import align_file

    result = align_file(synced, lever_arm, out)
    if json:
        print_json(result.as_dict() | {"output": str(out) if out else None})
        return
    rows = [
        ["q_sensor_body (w,x,y,z)", " ".join(f"{x:+.5f}" for x in result.q_sensor_body)],
        ["  angle [°]", f"{_angle_deg(result.q_sensor_body):.3f}"],
        ["q_earth_omc (w,x,y,z)", " ".join(f"{x:+.5f}" for x in result.q_earth_omc)],
        ["gyr_bias [°/s]", " ".join(f"{x:+.3f}" for x in np.degrees(result.gyr_bias))],
        ["acc_bias [m/s²]", " ".join(f"{x:+.3f}" for x in result.acc_bias)],
        ["g [m/s²]", f"{result.g:.4f}"],
        ["e_gyr [°/s]", f"{result.e_gyr_dps:.3f}"],
        ["e_acc [m/s²]", f"{result.e_acc:.4f}"],
    ]
    if result.lever_arm_m is not None and result.lag_s is not None:  # both are fitted together
        rows += [
            ["lever arm [mm]", " ".join(f"{x:+.1f}" for x in 1e3 * result.lever_arm_m)],
            ["IMU lag [ms]", f"{1e3 * result.lag_s:+.2f}"],
        ]
    print_table("Frame alignment", ["quantity", "value"], rows, caption=f"written to {out}" if out else None)


@app.command("annotate")
def annotate_cmd(
    trial: Annotated[Path, typer.Argument(help="trial in BROAD format (.hdf5/.mat)")],
    intervals: Annotated[
        Path | None,
        typer.Option(
            "--intervals", help='motion intervals: CSV "start_s,end_s" rows or JSON {"motion": [[s, e], ...]}'
        ),
    ] = None,
    threshold: Annotated[
        float,
        typer.Option("--threshold", callback=positive, help="rate threshold in °/s (1 Hz low-passed gyroscope norm)"),
    ] = 3.0,
    min_rest: Annotated[
        float,
        typer.Option("--min-rest", callback=non_negative, help="shorter rest between motions counts as motion, s"),
    ] = 2.0,
    out: OutOpt = None,
    json: JsonOpt = False,
) -> None:
    """Rest/motion labels (the `movement` array) from the gyroscope and OMC positions, or from an intervals file."""
    from broadbench.prep.build import annotate_file

    result = annotate_file(trial, out, intervals=intervals, threshold_dps=threshold, min_rest_s=min_rest)
    if json:
        print_json(result.as_dict() | {"output": str(out) if out else None})
        return
    ann = result.annotation
    print_table(
        f"Motion intervals ({ann.source})",
        ["#", "start [s]", "end [s]", "length [s]"],
        [[str(i + 1), a, b, b - a] for i, (a, b) in enumerate(ann.intervals)],
        caption=f"{ann.motion_s:.1f} s of motion; "
        f"{result.agreement_with_file:.1%} of samples agree with the file's labels"
        + (f"; written to {out}" if out else ""),
    )


@app.command("build")
def build_cmd(
    config: Annotated[
        Path, typer.Argument(help="build configuration (JSON; see docs/prep.md, 'Build your own benchmark')")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="dataset folder to write (data_hdf5/, data_mat/)")],
    formats: Annotated[
        list[str] | None, typer.Option("--format", help="hdf5 and/or mat (repeatable; default both)")
    ] = None,
    json: JsonOpt = False,
) -> None:
    """Synchronize, align, annotate and write every trial of a configuration in BROAD format with trials.json.

    Raw files (.hdf5/.mat/.npz): IMU with imu_gyr [rad/s], imu_acc [m/s²], imu_mag [µT] (N×3,
    sensor frame) and sampling_rate [Hz]; OMC with opt_quat (M×4, marker body to OMC frame, w first,
    NaN rows in gaps), opt_pos (M×3, m) and its nominal sampling_rate. The configuration has
    "trials": [{"name", "imu", "omc", "description", "groups", "intervals"}], "alignment" (an
    alignment recording {"imu", "omc", "lever_arm"} or an alignment JSON from `prep align -o`, also
    per trial) and optional "groups" definitions; relative paths start at the configuration's folder.
    """
    from broadbench.prep.build import build
    from broadbench.prep.write import FORMATS

    result = build(config, out, tuple(formats) if formats else FORMATS)
    if json:
        print_json(result.as_dict())
        return
    print_table(
        f"Built {len(result.trials)} trials in {result.root}",
        ["trial", "offset [s]", "drift [ppm]", "sync RMSE [°/s]", "motion [s]", "ground truth"],
        [
            [
                t.name,
                f"{t.sync.offset_s:.4f}",
                f"{t.sync.drift_ppm:.1f}",
                t.sync.rmse_dps,
                t.annotation.motion_s,
                f"{t.ground_truth_fraction:.1%}",
            ]
            for t in result.trials
        ],
        caption="load it with `broadbench data list --data " + str(result.root) + "`",
    )
    for label, a in result.alignments.items():
        console.print(
            f"alignment {label}: body {_angle_deg(a.q_sensor_body):.2f}° from sensor, "
            f"e_gyr {a.e_gyr_dps:.2f} °/s, e_acc {a.e_acc:.3f} m/s²",
            markup=False,
        )
