"""analysis/analyze.py: the other estimators' overview computed from the file alone (as the demo's
report helper does) is the overview computed in-process."""

from __future__ import annotations

import json

from xsarm_twist.analysis.analyze import complete_analysis, estimator_overalls, summarize_recording
from xsarm_twist.analysis.recording import read_recording
from xsarm_twist.core.estimators import ESTIMATORS


def test_estimator_overalls_from_the_file_equal_the_in_process_overview(demo_run, tmp_path):
    demo = json.loads((demo_run / "summary.json").read_text())
    est, qsrc = demo["estimator"], demo["qdot_source"]
    analysis = summarize_recording(read_recording(demo_run / "run.mcap"), estimator=est, qdot_source=qsrc)
    overalls = estimator_overalls(demo_run / "run.mcap", est, qsrc)
    assert set(overalls) == set(ESTIMATORS) - {est}
    json.dumps(overalls)  # plain data: it crosses a process boundary
    static = {"equations": [], "sweep": {}, "sweep_png": ""}
    here = complete_analysis(analysis, static=static).summary["estimators"]
    handed = complete_analysis(analysis, static=static, overalls=overalls).summary["estimators"]
    assert handed == here  # every estimator, the description and the classroom_timer baseline included
