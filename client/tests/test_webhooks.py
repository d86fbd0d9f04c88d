"""verify_signature and the no-worker notice of waiting."""

from __future__ import annotations

import dusk
from dusk.watch import NO_WORKER, WORKER_BACK, WorkerWatch
from dusk.webhooks import signature

BODY = b'{"event":"job.ended","job":1}'


def test_a_signature_made_with_the_secret_verifies() -> None:
    sig = signature("s3cret", 1_700_000_000, BODY)
    assert sig.startswith("sha256=")
    assert dusk.verify_signature("s3cret", "1700000000", BODY, sig, now=1_700_000_010)


def test_the_coordinators_vector_verifies() -> None:
    # The same vector as coordinator/src/notify/sign.rs's a_known_vector_matches.
    expected = "sha256=fc4913c41a7bf793267e2a384f3261c9436ec2cd097bd745e7b0d99113f510ec"
    assert dusk.verify_signature("key", 1, b"x", expected, tolerance=None)


def test_a_changed_body_secret_or_time_fails() -> None:
    sig = signature("s3cret", 100, BODY)
    assert not dusk.verify_signature("s3cret", 100, BODY + b" ", sig, now=100)
    assert not dusk.verify_signature("other", 100, BODY, sig, now=100)
    assert not dusk.verify_signature("s3cret", 101, BODY, sig, now=100)
    assert not dusk.verify_signature("s3cret", "x", BODY, sig, now=100)


def test_an_old_timestamp_is_refused_unless_told_otherwise() -> None:
    sig = signature("s3cret", 100, BODY)
    assert not dusk.verify_signature("s3cret", 100, BODY, sig, now=100 + 301)
    assert dusk.verify_signature("s3cret", 100, BODY, sig, now=1e9, tolerance=None)


def test_no_worker_is_said_once_and_again_only_after_one_came_back() -> None:
    answers = iter([False, False, None, True, True, False, False])
    watch = WorkerWatch(lambda: next(answers))
    notices = [watch.look() for _ in range(7)]
    assert notices == [NO_WORKER, None, None, WORKER_BACK, None, NO_WORKER, None]


def test_a_connected_farm_says_nothing() -> None:
    watch = WorkerWatch(lambda: True)
    assert [watch.look() for _ in range(3)] == [None, None, None]
