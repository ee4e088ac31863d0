"""scripts/quickstart.py, the main job: its defaults and the closing paragraph's reading of the
short run's score (the run itself is measured on a fresh clone, not in the suite)."""

from __future__ import annotations

import textwrap


def test_defaults_are_the_measured_main_job(script):
    """3M timesteps: the budget the README's time is measured with."""
    q = script("quickstart")
    args = q.build_parser().parse_args([])
    assert (args.timesteps, args.torch_threads, args.suite) == (3e6, None, "small")
    # two update threads on an idle machine of two cores or more, one otherwise
    assert q.update_threads(busy=0.1, cpus=2) == 2
    assert q.update_threads(busy=0.6, cpus=2) == 1
    assert q.update_threads(busy=0.0, cpus=1) == 1


def test_closing_paragraph_says_what_the_short_run_score_means(script):
    q = script("quickstart")
    low = q.short_run_sentence(0.0, 3_006_464, 268.0)
    assert "3.0M timesteps" in low and "4.5 minutes" in low
    assert "has not learned to hold station yet" in low and "At 0.00" in low
    high = q.short_run_sentence(0.93, 6_004_736, 540.0)
    assert "already holds station" in high and "not learned" not in high
    text = textwrap.fill(q.CLOSING.format(suite="small", short_run=low), 95)
    assert "{" not in text and "'small' suite" in text
    assert max(len(line) for line in text.splitlines()) <= 95


def test_busy_cores_sees_a_process_that_spins(script):
    """A child process spinning on one core shows as about one busy core."""
    import subprocess
    import sys

    q = script("quickstart")
    child = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        busy = q.busy_cores(0.5)
    finally:
        child.kill()
        child.wait()
    assert busy >= 0.7
