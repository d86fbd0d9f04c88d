"""Python client of the dusk render farm: submit scenes, follow jobs, fetch frames.

See client/README.md for the API and the ``dusk`` command line.
"""

from ._version import __version__
from .assets import Asset, find_assets, mesh_paths
from .client import Client, Job
from .errors import CoordinatorUnreachable, DuskError, JobFailed
from .models import (
    FrameStatus,
    JobPlan,
    JobStatus,
    TaskCounts,
    TimelineFrame,
    WorkerStatus,
    WorkerTask,
)
from .times import TimeRange
from .webhooks import verify_signature

__all__ = [
    "Asset",
    "Client",
    "CoordinatorUnreachable",
    "DuskError",
    "FrameStatus",
    "Job",
    "JobFailed",
    "JobPlan",
    "JobStatus",
    "TaskCounts",
    "TimeRange",
    "TimelineFrame",
    "WorkerStatus",
    "WorkerTask",
    "__version__",
    "find_assets",
    "mesh_paths",
    "verify_signature",
]
