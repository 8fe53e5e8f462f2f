"""Build your own benchmark: time synchronization, frame alignment, motion annotation and writing
trials in BROAD format (paper Section 4.2 and Appendices B and C)."""

from broadbench.prep.align import AlignResult, align
from broadbench.prep.annotate import Annotation, annotate_motion
from broadbench.prep.build import BuildResult, build, read_imu, read_omc, synchronize
from broadbench.prep.sync import SyncResult, sync
from broadbench.prep.write import TrialRecord, write_dataset, write_trial

__all__ = [
    "AlignResult",
    "Annotation",
    "BuildResult",
    "SyncResult",
    "TrialRecord",
    "align",
    "annotate_motion",
    "build",
    "read_imu",
    "read_omc",
    "sync",
    "synchronize",
    "write_dataset",
    "write_trial",
]
