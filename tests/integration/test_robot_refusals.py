"""A workstation's refusal of a request (not a planner's outcome) is shown as a refusal, at once.

A real workstation process whose rate limit refuses every message, and the
real robot command: the job fails with the workstation's words about the
request, naming its id, instead of blaming the problem or the link.
"""

from __future__ import annotations

from robot_jobs import report_line, robot_job, wall_seconds


def test_a_rate_limited_request_is_shown_as_refused_with_its_id() -> None:
    done = robot_job("--quiet", "--rate", "0.001", "--burst", "0")
    assert done.returncode == 1, done.stderr[-3000:]
    failure = report_line(done, "failure: ")
    assert failure.startswith("failure: the workstation refused request r1-"), failure
    assert ": limit: expected at most 0.001 messages a second (burst 0), found more; slow down" in failure
    wall = report_line(done, "time: ")
    assert wall_seconds(wall) < 30.0, wall    # answered, not waited out (--reply-timeout 60)
