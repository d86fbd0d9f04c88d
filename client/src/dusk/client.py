"""The Python API: a :class:`Client` for a coordinator, a :class:`Job` handle.

>>> import dusk
>>> client = dusk.Client("http://127.0.0.1:8470", token)
>>> job = client.submit("scenes/phong.json", size="256x256", tile=128)
>>> job.wait()                    # a progress bar on stderr; raises if it fails
>>> job.fetch("out/phong")        # [PosixPath('out/phong/0000.png')]
"""

from __future__ import annotations

import logging
import math
import os
import getpass
import secrets
import socket
import sys
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, Self, get_args
from urllib.parse import quote

import requests
from tqdm import tqdm

from . import pages
from .assets import find_assets, upload_missing
from .config import coordinator_urls, require_token, resolve
from .errors import CoordinatorUnreachable, DuskError, JobFailed
from .frames import parse_frames
from .http import Transport, describe
from .models import (
    FrameAttempts,
    FrameStatus,
    JobPlan,
    JobStatus,
    TimelineFrame,
    WorkerStatus,
    timeline_from_json,
)
from .scene import Scene, SceneError
from .scenes import load_scene
from .text import noun, plural, printable
from .times import Hours, TimeRange, format_time_of_day, still_overrides
from .video import DEFAULT_FPS, encode
from .watch import WorkerWatch

log = logging.getLogger("dusk")

#: How often waiting on a job looks whether any worker is connected, seconds.
WORKER_LOOK_EVERY = 2.0

Frames = str | int | Iterable[int]
Size = str | tuple[int, int]
Format = Literal["png", "png16", "exr"]
"""An output format: 8-bit sRGB PNG (the default), 16-bit PNG, or linear
32-bit float OpenEXR."""
FORMATS: tuple[str, ...] = get_args(Format)

#: Frames asked for in one page of a job's frames (the most a page holds).
FRAME_PAGE = 1000


class Client:
    """A connection to a coordinator, with a client token.

    ``url`` is one coordinator's address, or several replicas' (a list, or
    one string with commas) tried in order, each request starting from the
    one that last answered (see :mod:`dusk.http`). ``timeout`` bounds each
    request (seconds); ``retries`` and ``backoff`` set how often and how
    patiently requests that are safe to repeat are sent again after a
    connection failure or a 5xx answer. ``token`` may be ``None`` only for
    :meth:`health`. ``ca_file`` is a PEM CA certificate (or a bundle) to
    trust for ``https://`` coordinators besides the built-in roots
    (certifi's): the CA that signed the coordinator's ``--tls-cert``.
    """

    def __init__(
        self,
        url: str | Sequence[str],
        token: str | None,
        *,
        timeout: float = 60.0,
        retries: int = 3,
        backoff: float = 0.5,
        session: requests.Session | None = None,
        ca_file: str | os.PathLike[str] | None = None,
    ) -> None:
        self.urls = coordinator_urls(url)
        self.http = Transport(
            self.urls,
            token,
            timeout=timeout,
            retries=retries,
            backoff=backoff,
            session=session,
            ca_file=ca_file,
        )

    @classmethod
    def from_env(
        cls,
        env: Mapping[str, str] | None = None,
        *,
        timeout: float = 60.0,
        retries: int = 3,
        backoff: float = 0.5,
    ) -> Client:
        """A client set up from the environment, as the ``dusk`` command is.

        The coordinators from ``$DUSK_COORDINATOR``, else ``DIR/address``
        with ``DIR`` = ``$DUSK_DATA``, else ``http://127.0.0.1:8470``; the
        token from ``$DUSK_TOKEN``, else ``DIR/client.token``; the CA file
        from ``$DUSK_CA_FILE`` (:func:`dusk.config.resolve`). ``env``
        defaults to ``os.environ``. No token anywhere is a DuskError
        (``no_token``) saying where one may come from.
        """
        settings = resolve(env=env)
        return cls(
            settings.urls,
            require_token(settings),
            timeout=timeout,
            retries=retries,
            backoff=backoff,
            ca_file=settings.ca_file,
        )

    @property
    def url(self) -> str:
        """The coordinator requests go to first: the one that last answered."""
        return self.http.url

    def __repr__(self) -> str:
        shown = self.urls[0] if len(self.urls) == 1 else list(self.urls)
        return f"Client({shown!r})"

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the pooled connections (and remove the CA bundle, if any)."""
        self.http.close()

    def health(self) -> dict[str, Any]:
        """``GET /v1/health``: ``{"status": "ok", "version": ...}``; needs no token."""
        data = self.http.json("GET", "/v1/health", retry=True)
        if not isinstance(data, dict):
            raise DuskError(
                None, "bad_response", "GET /v1/health: the answer is not an object"
            )
        return data

    def submit(
        self,
        scene: str | os.PathLike[str] | Mapping[str, Any] | Scene,
        frames: Frames | None = None,
        size: Size | None = None,
        aa: int | None = None,
        glossy_samples: int | None = None,
        tile: int | None = None,
        name: str | None = None,
        priority: int = 0,
        overrides: Mapping[str, Any] | None = None,
        base_dir: str | os.PathLike[str] | None = None,
        client_token: str | None = None,
        requires: Sequence[str] | None = None,
        *,
        times: TimeRange | None = None,
        time: Hours | None = None,
        format: Format | None = None,
        notify: str | None = None,
        submitted_by: str | None = None,
        target_error: float | None = None,
        params: Mapping[str, Any] | None = None,
    ) -> Job:
        """Upload the scene's missing meshes, then submit it as a job.

        ``scene`` is a scene file's path (JSON, or a ``.py`` scene script,
        which is run here: see :mod:`dusk.scene`), a scene dict, or a
        :class:`dusk.scene.Scene`. Mesh paths are relative to ``base_dir``,
        by default the scene file's (or script's) folder; a dict or Scene
        with meshes needs ``base_dir``. ``frames`` is a frame list in the
        renderer's grammar (``"0-509x10"``) or an iterable of frame numbers;
        all frames when ``None``. ``size`` (``"WxH"`` or ``(w, h)``), ``aa``
        ``glossy_samples`` and ``target_error`` (adaptive sampling's
        ``render.targetError``) override the scene's ``render`` values and
        win over the same keys in ``overrides`` (the API's overrides object,
        e.g. ``{"numFrames": 24}``). ``tile`` splits each frame into tiles
        of that side; one task a frame when ``None``. ``name`` defaults to
        the scene file's stem.

        ``params`` are keyword arguments for a scene script's ``scene()``
        (``{"look": "seed"}``; ``dusk submit --param look=seed``); with a
        JSON file, a dict or a Scene they are a DuskError (``bad_param``).

        The submission carries a ``client_token`` (``client_token``, else a
        fresh random one) that is sent again if the POST is retried after a
        lost answer, so a retry never makes a second job. Given explicitly,
        it makes submitting again return the first job: a long render
        interrupted on the client's side is resumed, not restarted.

        ``requires`` names worker pools: the job's tasks go only to workers
        that have every one of these tags (``dusk-worker --tags``).

        ``times`` renders a range of times of day: a :class:`TimeRange`,
        e.g. ``TimeRange.parse("17:00-17:30", step=0.05)``, whose frames
        become the scene's animation (``startTimeOfDay``, ``timeIncrement``,
        ``numFrames``; see :mod:`dusk.times`); ``frames`` then selects
        among them. ``time`` (hours, ``17.5`` or ``"17:30"``) renders one
        still at that time of day. Either wins over the same keys in
        ``overrides``; giving both is a DuskError (``bad_times``).

        ``format`` is the frames' format: ``"png"`` (8-bit sRGB after the
        tone curve, the coordinator's default), ``"png16"`` (16 bits, the
        same curve) or ``"exr"`` (linear radiance, 32-bit float); another
        is a DuskError (``bad_request``) before anything is uploaded.

        ``notify`` is a URL the coordinator POSTs a signed event to when
        the job is done, failed or cancelled (see :func:`verify_signature`);
        ``""`` sends none even when the farm has a default. The host must
        be on loopback or on the coordinator's ``--notify-allow`` list.

        ``submitted_by`` is who the farm's dashboard shows as the job's
        submitter: ``user@host`` of this process by default; ``""`` for
        none. It is a label for people, not an identity.
        """
        check_format(format)
        if times is not None and time is not None:
            raise DuskError(
                None, "bad_times", "give times (a range) or time (a still), not both"
            )
        if times is not None and not isinstance(times, TimeRange):
            raise TypeError(
                f"times must be a dusk.TimeRange, not {type(times).__name__}"
            )
        if params and not isinstance(scene, (str, os.PathLike)):
            raise DuskError(
                None,
                "bad_param",
                "params are for scene scripts (a .py path), not a "
                f"{type(scene).__name__}",
            )
        if isinstance(scene, Scene):
            scene_json: dict[str, Any] = _scene_json(scene)
            folder = None if base_dir is None else Path(base_dir)
        elif isinstance(scene, Mapping):
            scene_json = dict(scene)
            folder = None if base_dir is None else Path(base_dir)
        elif isinstance(scene, (str, os.PathLike)):
            path = Path(scene)
            scene_json = load_scene(path, params)
            folder = path.parent if base_dir is None else Path(base_dir)
            if name is None:
                name = path.stem
        else:
            raise TypeError(
                f"scene must be a path, a dict or a Scene, not {type(scene).__name__}"
            )

        # What the frames came to, for the farm's refusals of them.
        note = None
        if times is not None:
            overrides = {**(overrides or {}), **times.overrides()}
            note = f"{times.describe()}: {plural(times.num_frames, 'frame')}"
        elif time is not None:
            still = still_overrides(time, scene_json)
            overrides = {**(overrides or {}), **still}
            note = f"time {format_time_of_day(still['startTimeOfDay'])}: 1 frame"

        if size is not None:
            aspect = aspect_note(scene_json, parse_size(size))
            if aspect:
                log.warning("%s", aspect)

        assets = find_assets(scene_json, folder)
        for asset in upload_missing(self.http, assets):
            log.info(
                "uploaded %s (%d bytes, sha256 %s)",
                asset.path,
                asset.size,
                asset.sha256,
            )

        body = job_body(
            scene_json,
            assets={a.path: a.sha256 for a in assets},
            frames=frames,
            size=size,
            aa=aa,
            glossy_samples=glossy_samples,
            target_error=target_error,
            tile=tile,
            name=name,
            priority=priority,
            overrides=overrides,
            client_token=client_token or secrets.token_hex(16),
            requires=requires,
            format=format,
            notify=notify,
            submitted_by=default_submitter() if submitted_by is None else submitted_by,
        )
        # 201 for a new job; 200 when a retry's token matched the first try's.
        try:
            data = self._post_job(body)
        except DuskError as err:
            if note is None or err.code not in ("too_large", "bad_frames"):
                raise
            # The farm's own refusal, with what the range came to.
            raise DuskError(err.status, err.code, f"{err.message} ({note})") from err
        status = JobStatus.from_json(data)
        return Job(self, status.id, status)

    def _post_job(self, body: dict[str, Any]) -> Any:
        """POSTs a job; again without ``submitted_by`` to a coordinator
        older than it (which refuses fields it does not know)."""
        try:
            return self.http.json(
                "POST", "/v1/jobs", json=body, expect=(200, 201), retry=True
            )
        except DuskError as err:
            older = err.code == "bad_request" and "submitted_by" in err.message
            if not older or "submitted_by" not in body:
                raise
            body = {k: v for k, v in body.items() if k != "submitted_by"}
            return self.http.json(
                "POST", "/v1/jobs", json=body, expect=(200, 201), retry=True
            )

    def job(self, job_id: int) -> Job:
        """A handle on an existing job, fetched now (a DuskError if there is none)."""
        job = Job(self, job_id)
        job.status()
        return job

    def jobs(
        self,
        *,
        page_size: int | None = None,
        state: str | None = None,
        name: str | None = None,
    ) -> list[Job]:
        """Every job, newest first, following the list's pages (``page_size``
        jobs a request; the coordinator's default when ``None``); their
        ``last_status`` has no ``frames``. ``state`` keeps the jobs in that
        state (``queued``, ``running``, ``paused``, ``done``, ``failed`` or
        ``cancelled``), ``name`` those whose name contains it (ASCII letters
        without case)."""
        return list(self.iter_jobs(page_size=page_size, state=state, name=name))

    def iter_jobs(
        self,
        *,
        page_size: int | None = None,
        state: str | None = None,
        name: str | None = None,
    ) -> Iterator[Job]:
        """:meth:`jobs` one at a time, asking for each page as it is reached."""
        filters = {k: v for k, v in (("state", state), ("name", name)) if v is not None}
        for item in pages.items(
            self.http, "/v1/jobs", "jobs", limit=page_size, filters=filters
        ):
            status = JobStatus.from_json(item)
            yield Job(self, status.id, status)

    def farm(self) -> dict[str, Any]:
        """The farm at a glance (``GET /v1/farm``): jobs, tasks and workers
        by state, tiles accepted each minute of the last hour, and the frames
        finished last (coordinator/API.md, "Farm")."""
        answer = self.http.json("GET", "/v1/farm", retry=True)
        if not isinstance(answer, dict):
            raise DuskError(None, "bad_response", "farm: the answer is not an object")
        return answer

    def workers(self, *, page_size: int | None = None) -> list[WorkerStatus]:
        """Every worker the farm has seen, by name, following the list's
        pages (``page_size`` workers a request; the coordinator's default
        when ``None``)."""
        return list(self.iter_workers(page_size=page_size))

    def iter_workers(self, *, page_size: int | None = None) -> Iterator[WorkerStatus]:
        """:meth:`workers` one at a time, asking for each page as it is reached."""
        for item in pages.items(self.http, "/v1/workers", "workers", limit=page_size):
            yield WorkerStatus.from_json(item)

    def any_worker_connected(self) -> bool | None:
        """Whether any worker is connected (listed in a state other than
        ``offline``); ``None`` if the coordinator cannot say (an older one
        without ``GET /v1/workers``, or a failed request)."""
        try:
            return any(w.state != "offline" for w in self.iter_workers())
        except DuskError as err:
            log.debug("listing workers: %s", err)
            return None

    def revoke_worker(self, name: str) -> None:
        """Revoke a worker's own credential: it is refused within seconds
        and cannot register again under its name; no other worker is
        disturbed."""
        route = f"/v1/workers/{quote(name, safe='')}/credential"
        self.http.json("DELETE", route, retry=True)

    def unquarantine(self, name: str) -> WorkerStatus:
        """Let a quarantined worker take work again (once its machine or
        build is mended); the worker as it is now."""
        route = f"/v1/workers/{quote(name, safe='')}/quarantine"
        return WorkerStatus.from_json(self.http.json("DELETE", route, retry=True))

    def drain(self, name: str) -> WorkerStatus:
        """Ask a worker to finish its task, take no more and exit; the worker
        as it is now (``draining``). Asking again changes nothing, so the
        request is retried like a read."""
        route = f"/v1/workers/{quote(name, safe='')}/drain"
        return WorkerStatus.from_json(self.http.json("POST", route, retry=True))


class Job:
    """A handle on one job. Each method asks the coordinator afresh.

    ``last_status`` is the most recent :class:`JobStatus` any method got
    (``None`` until one did), for callers that want no extra request.
    """

    def __init__(
        self, client: Client, job_id: int, status: JobStatus | None = None
    ) -> None:
        self.client = client
        self.id = job_id
        self.last_status = status

    def __repr__(self) -> str:
        state = self.last_status.state if self.last_status else "?"
        return f"Job({self.id}, {state})"

    @property
    def state(self) -> str:
        """The state in ``last_status`` (so listed jobs have it at once);
        asks the coordinator only when no status was seen yet. Call
        :meth:`status` for the state now."""
        status = self.last_status if self.last_status is not None else self.status()
        return status.state

    @property
    def _route(self) -> str:
        return f"/v1/jobs/{self.id}"

    def _update(self, data: Any) -> JobStatus:
        self.last_status = JobStatus.from_json(data)
        return self.last_status

    def status(self) -> JobStatus:
        """Refresh: the job with its frames, as the coordinator has it now."""
        data = self.client.http.json("GET", self._route, retry=True)
        return self._update(self._with_every_frame(data))

    def summary(self) -> JobStatus:
        """Refresh the job's state and counts, with at most its first 1,000
        frames (one request, whatever the job's length)."""
        return self._update(self.client.http.json("GET", self._route, retry=True))

    def _with_every_frame(self, data: Any) -> Any:
        """The job's view with all its frames: a view holds the first
        1,000, and ``frames_next`` is the cursor of the rest, paged from
        ``GET /v1/jobs/{id}/frames`` (coordinators before paging send
        every frame and no cursor)."""
        if not isinstance(data, dict) or not isinstance(data.get("frames"), list):
            return data
        after = data.get("frames_next")
        while after:
            page = self.client.http.json(
                "GET",
                f"{self._route}/frames",
                params={"after": after, "limit": str(FRAME_PAGE)},
                retry=True,
            )
            data["frames"].extend(page["frames"])
            after = page.get("next")
        return data

    def wait(
        self,
        progress: bool = True,
        poll: float = 0.25,
        timeout: float | None = None,
        notices: bool = False,
    ) -> JobStatus:
        """Poll every ``poll`` seconds until the job is finished.

        With ``progress``, a bar on stderr counts frames done and shows the
        coordinator's tiles per second and ETA (its own figures, which know
        about tiles in flight; tqdm's would only see whole frames). Returns
        the final status if the job is done; raises :class:`JobFailed` if it
        ended failed or cancelled, and a DuskError with code ``timeout`` if
        ``timeout`` seconds pass first.

        With ``notices`` (as ``dusk wait`` does), it also says on stderr
        when the farm has no connected worker, once, and again only after
        one connected in between (:mod:`dusk.watch`).
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        status = self.summary()
        watch = WorkerWatch(self.client.any_worker_connected)
        next_look = time.monotonic()
        with tqdm(
            total=status.frames_total or None,
            initial=status.frames_done,
            desc=f"job {self.id}",
            unit="frame",
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
            + noun(status.frames_total, "frame")
            + " [{elapsed}{postfix}]",
            file=sys.stderr,
            disable=not progress,
            dynamic_ncols=True,
            # Redraws are this loop's alone (below): update() never draws.
            mininterval=math.inf,
        ) as bar:
            drawn = -math.inf
            while True:
                bar.set_postfix_str(_rate(status), refresh=False)
                bar.update(status.frames_done - bar.n)
                if status.finished or time.monotonic() - drawn >= redraw_every():
                    bar.refresh()
                    drawn = time.monotonic()
                if status.finished:
                    break
                if notices and time.monotonic() >= next_look:
                    next_look = time.monotonic() + WORKER_LOOK_EVERY
                    notice = watch.look()
                    if notice:
                        bar.write(f"job {self.id}: {notice}", file=sys.stderr)
                if deadline is not None and time.monotonic() >= deadline:
                    raise DuskError(
                        None,
                        "timeout",
                        f"job {self.id} is still {status.state} after {timeout:g} s",
                    )
                time.sleep(poll)
                status = self.summary()
        if status.raw.get("frames_next"):
            status = self.status()  # the frames past the view's first page
        if status.state != "done":
            raise JobFailed(status)
        return status

    def fetch(
        self,
        out_dir: str | os.PathLike[str],
        progress: bool = False,
        video: str | os.PathLike[str] | None = None,
        fps: float = DEFAULT_FPS,
        frames: Frames | None = None,
    ) -> list[Path]:
        """Download the finished frames as ``out_dir/%04d.png`` (frame
        number), or ``%04d.exr`` for an EXR job.

        A file already there is kept, not downloaded again; frames are
        written to a temporary name and renamed, so a file with the final
        name is always complete. Returns the paths of every finished frame,
        in frame order. Unfinished frames are left out (a running job can
        be fetched again later). ``frames`` (a list in the renderer's
        grammar, ``"0-9x3"``, or frame numbers) fetches only those; one the
        job does not have is a DuskError (``bad_frames``).

        With ``video``, the finished frames are then encoded, in frame
        order, into that file at ``fps`` frames a second (H.264, see
        :func:`dusk.video.encode`); not for EXR frames (linear radiance).
        """
        status = self.status()  # first, so a wrong id leaves no empty folder
        if video is not None and status.format == "exr":
            raise DuskError(
                None,
                "bad_request",
                f"job {self.id}'s frames are EXR (linear radiance): no video of them; "
                "submit as png or png16 for a video",
            )
        wanted = _selected(status, frames)
        folder = Path(out_dir)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise DuskError(
                None, "io_error", f"cannot create {folder}: {err.strerror or err}"
            ) from err
        done = [
            f
            for f in status.frames or []
            if f.done and (wanted is None or f.frame in wanted)
        ]
        ext = "exr" if status.format == "exr" else "png"
        paths: list[Path] = []
        bar = tqdm(
            done,
            desc=f"fetch job {self.id}",
            unit="frame",
            file=sys.stderr,
            disable=not progress or not done,
            mininterval=redraw_every(),
        )
        for frame in bar:
            dest = folder / f"{frame.frame:04d}.{ext}"
            if not dest.exists():
                self._download(frame, dest)
            paths.append(dest)
        if video is not None:
            if not paths:
                raise DuskError(
                    None, "no_frames", f"job {self.id} has no finished frames to encode"
                )
            encode(paths, video, fps)
        return paths

    def thumbnail(
        self,
        frame: int,
        out: str | os.PathLike[str] | None = None,
        size: int | None = None,
    ) -> bytes:
        """A small 8-bit PNG of a frame, finished or with the tiles in so far
        (grey where a tile is missing): ``size`` pixels on its longest side
        (16 to 1024, the coordinator's default 256; never larger than the
        frame). EXR frames are tone-mapped as the PNG output is. Written to
        ``out`` too when given. Returns the PNG's bytes."""
        params = None if size is None else {"size": str(_integer("size", size))}
        route = f"{self._route}/frames/{_integer('frame', frame)}/thumbnail"
        response = self.client.http.request("GET", route, params=params, retry=True)
        png = response.content
        if out is not None:
            dest = Path(out)
            tmp = dest.with_name(f".{dest.name}.{secrets.token_hex(4)}.part")
            try:
                tmp.write_bytes(png)
                os.replace(tmp, dest)
            except OSError as err:
                tmp.unlink(missing_ok=True)
                raise DuskError(
                    None, "io_error", f"cannot write {dest}: {err.strerror or err}"
                ) from err
        return png

    def _download(self, frame: FrameStatus, dest: Path) -> None:
        route = frame.url if frame.url and frame.url.startswith("/") else None
        route = route or f"{self._route}/frames/{frame.frame}"
        http = self.client.http
        # A download cut short is asked of the next coordinator, if there is
        # one it has not been cut short by (a GET is safe to repeat).
        failures: list[tuple[str, str]] = []
        while True:
            response = http.request("GET", route, stream=True, retry=True)
            url = http.url  # the one that answered
            tmp = dest.with_name(f".{dest.name}.{secrets.token_hex(4)}.part")
            try:
                with response, tmp.open("xb") as f:
                    for chunk in response.iter_content(1 << 16):
                        f.write(chunk)
                    f.flush()
                    os.fsync(f.fileno())
                os.replace(tmp, dest)
                return
            except requests.RequestException as err:
                tmp.unlink(missing_ok=True)
                reason = describe(err, http.timeout)
                if len(failures) + 1 >= len(http.urls):
                    raise CoordinatorUnreachable(url, reason, others=failures) from err
                failures.append((url, reason))
                http.fail_over(url, f"GET {route}", reason)
            except OSError as err:
                tmp.unlink(missing_ok=True)
                raise DuskError(
                    None, "io_error", f"cannot write {dest}: {err.strerror or err}"
                ) from err
            except BaseException:
                tmp.unlink(missing_ok=True)
                raise

    def cancel(self) -> JobStatus:
        """Stop handing out the job's tasks; finished frames stay."""
        return self._update(self.client.http.json("POST", f"{self._route}/cancel"))

    def pause(self) -> JobStatus:
        """Lease nothing more from the job; tasks already leased finish
        and their tiles are kept."""
        return self._update(self.client.http.json("POST", f"{self._route}/pause"))

    def resume(self) -> JobStatus:
        """Let a paused job run again."""
        return self._update(self.client.http.json("POST", f"{self._route}/resume"))

    def attempts(self, frame: int) -> FrameAttempts:
        """A frame's tasks, each with every attempt at it: worker, start and
        end, outcome, failure message and render log."""
        return FrameAttempts.from_json(
            self.client.http.json("GET", f"{self._route}/frames/{frame}/attempts")
        )

    def plan(self) -> JobPlan:
        """What ``dusk-render explain`` says of the job's effective scene,
        with the overrides it was submitted with."""
        return JobPlan.from_json(
            self.client.http.json("GET", f"{self._route}/plan", retry=True)
        )

    def timeline(self) -> list[TimelineFrame]:
        """The job's frames in frame order, each with its place in the
        preview-first dispatch order, first lease, finish, cost and error."""
        return timeline_from_json(
            self.client.http.json("GET", f"{self._route}/timeline", retry=True)
        )

    def requeue(self, frames: Frames) -> dict[str, Any]:
        """Render ``frames`` (a list such as ``"3,10-12"`` or numbers) again,
        in any job state; each frame's old image is served until its new one
        is complete. The answer names the frames and, when no connected
        worker can take them, says why (``warning``)."""
        answer = self.client.http.json(
            "POST", f"{self._route}/requeue", json={"frames": frame_list(frames)}
        )
        if not isinstance(answer, dict):
            raise DuskError(
                None, "bad_response", "requeue: the answer is not an object"
            )
        return answer

    def retry(self) -> JobStatus:
        """Queue a failed or cancelled job's unfinished tasks again."""
        return self._update(self.client.http.json("POST", f"{self._route}/retry"))

    def set_priority(self, priority: int) -> JobStatus:
        """Change the priority (higher is handed out first)."""
        return self._update(
            self.client.http.json(
                "PATCH", self._route, json={"priority": int(priority)}
            )
        )

    def rename(self, name: str) -> JobStatus:
        """Change the job's name."""
        return self._update(
            self.client.http.json("PATCH", self._route, json={"name": name})
        )

    def delete(self) -> None:
        """Delete the job, its tasks and its files on the coordinator."""
        self.client.http.request("DELETE", self._route, expect=(200, 204))
        self.last_status = None


def _scene_json(scene: Scene) -> dict[str, Any]:
    try:
        return scene.to_dict()
    except (SceneError, TypeError) as err:
        raise DuskError(None, "bad_scene", f"scene: {err}") from err


def default_submitter() -> str:
    """``user@host`` of this process, as far as the system says."""
    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = "unknown"
    return f"{user}@{socket.gethostname() or 'localhost'}"


def job_body(
    scene: Mapping[str, Any],
    *,
    assets: Mapping[str, str],
    frames: Frames | None = None,
    size: Size | None = None,
    aa: int | None = None,
    glossy_samples: int | None = None,
    target_error: float | None = None,
    tile: int | None = None,
    name: str | None = None,
    priority: int = 0,
    overrides: Mapping[str, Any] | None = None,
    client_token: str | None = None,
    requires: Sequence[str] | None = None,
    format: Format | None = None,
    notify: str | None = None,
    submitted_by: str | None = None,
) -> dict[str, Any]:
    """The ``POST /v1/jobs`` body; optional fields are left out when unset.

    Values are checked only for type and shape here; ranges (sizes, aa,
    frames past the animation) are the coordinator's to judge, with the
    renderer's own messages.
    """
    merged: dict[str, Any] = dict(overrides or {})
    if size is not None:
        merged["width"], merged["height"] = parse_size(size)
    if aa is not None:
        merged["aa"] = _integer("aa", aa)
    if glossy_samples is not None:
        merged["glossySamples"] = _integer("glossy_samples", glossy_samples)
    if target_error is not None:
        merged["targetError"] = _number("target_error", target_error)

    body: dict[str, Any] = {"scene": dict(scene), "assets": dict(assets)}
    if frames is not None:
        body["frames"] = frame_list(frames)
    if merged:
        body["overrides"] = merged
    if tile is not None:
        body["split"] = {"tile": _integer("tile", tile)}
    if name is not None:
        body["name"] = name
    body["priority"] = _integer("priority", priority)
    if client_token is not None:
        body["client_token"] = client_token
    if requires:
        if isinstance(requires, str) or not all(isinstance(t, str) for t in requires):
            raise TypeError("requires must be a sequence of tag strings")
        body["requires"] = list(requires)
    if format is not None:
        body["format"] = check_format(format)
    if notify is not None:
        if not isinstance(notify, str):
            raise TypeError("notify must be a URL string")
        body["notify"] = notify
    if submitted_by:
        body["submitted_by"] = submitted_by
    return body


def check_format(format: str | None) -> str | None:
    """``format`` if it is one of :data:`FORMATS` (or ``None``), else a DuskError."""
    if format is not None and format not in FORMATS:
        raise DuskError(
            None,
            "bad_request",
            f"format: unknown format {format!r}: expected {', '.join(FORMATS)}",
        )
    return format


def _selected(status: JobStatus, frames: Frames | None) -> set[int] | None:
    """The frames a fetch asks for, all of them the job's; ``None``: every one."""
    if frames is None:
        return None
    if isinstance(frames, str):
        wanted = set(parse_frames(frames))
    else:
        wanted = {int(f) for f in ([frames] if isinstance(frames, int) else frames)}
    have = {f.frame for f in status.frames or []}
    missing = sorted(wanted - have)
    if missing:
        shown = ", ".join(str(f) for f in missing[:5])
        raise DuskError(
            None,
            "bad_frames",
            f"frames: job {status.id} has no frame {shown}"
            + (f" (and {len(missing) - 5} more)" if len(missing) > 5 else ""),
        )
    return wanted


def aspect_note(scene: Mapping[str, Any], size: tuple[int, int]) -> str | None:
    """What a size of another aspect ratio than the scene's ``render`` size
    does to the view, if they differ by more than 1% (as ``dusk-render``
    says it): the camera keeps its vertical field of view, so a wider frame
    shows more at the sides and a narrower one crops them."""
    render = scene.get("render")
    if not isinstance(render, Mapping):
        return None
    width, height = render.get("width"), render.get("height")
    if (
        not (isinstance(width, int) and isinstance(height, int))
        or min(width, height) < 1
    ):
        return None
    was, now = width / height, size[0] / max(size[1], 1)
    if abs(now / was - 1.0) <= 0.01:
        return None
    shape, effect = (
        ("wider", "the view widens at the sides")
        if now > was
        else ("narrower", "the sides are cropped")
    )
    return (
        f"--size {size[0]}x{size[1]} ({now:.2f}:1) is {shape} than the scene's "
        f"{width}x{height} ({was:.2f}:1): the vertical field of view is kept, "
        f"so {effect}"
    )


def parse_size(size: Size) -> tuple[int, int]:
    """``"256x256"`` or ``(256, 256)`` as (width, height)."""
    if isinstance(size, str):
        w, sep, h = size.lower().partition("x")
        try:
            if sep:
                return int(w), int(h)
        except ValueError:
            pass
        raise DuskError(
            None, "bad_request", f"size {size!r}: expected WIDTHxHEIGHT, e.g. 256x256"
        )
    width, height = size
    return _integer("width", width), _integer("height", height)


def redraw_every() -> float:
    """Seconds between progress redraws: a terminal's bar moves smoothly,
    while one written into a log (stderr not a terminal) redraws at most
    once a second."""
    return 0.1 if sys.stderr.isatty() else 1.0


def frame_list(frames: Frames) -> str:
    """A frame list for the API: a string as given, numbers joined by commas."""
    if isinstance(frames, str):
        return frames.strip()
    if isinstance(frames, int):
        return str(_integer("frames", frames))
    numbers = [str(_integer("frames", f)) for f in frames]
    if not numbers:
        raise DuskError(None, "bad_frames", "frames: the list is empty")
    return ",".join(numbers)


def _integer(what: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise DuskError(
            None, "bad_request", f"{what}: expected an integer, got {value!r}"
        )
    return value


def _number(what: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DuskError(
            None, "bad_request", f"{what}: expected a number, got {value!r}"
        )
    return float(value)


def _rate(status: JobStatus) -> str:
    parts = [printable(status.state)]
    if status.tiles_per_second is not None:
        parts.append(f"{status.tiles_per_second:.1f} tiles/s")
    if status.eta_seconds is not None and not status.finished:
        parts.append(f"ETA {format_seconds(status.eta_seconds)}")
    return ", ".join(parts)


def format_seconds(seconds: float) -> str:
    """``75`` as ``1:15``, ``3700`` as ``1:01:40``: a duration at a glance."""
    total = max(0, round(seconds))
    hours, rest = divmod(total, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"
