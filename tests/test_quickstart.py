"""scripts/quickstart.py, the main job: its defaults and the closing paragraph's reading of the
short run's score (the run itself is measured on a fresh clone, not in the suite)."""

from __future__ import annotations

import textwrap


def test_defaults_are_the_measured_main_job(script):
    """3M timesteps on two update threads: the budget the README's time is measured with."""
    args = script("quickstart").build_parser().parse_args([])
    assert (args.timesteps, args.torch_threads, args.suite) == (3e6, 2, "small")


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
