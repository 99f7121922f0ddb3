"""``xsarm-twist analyze``: reproduces the demo's own summary, reads bags of the real stack, and
fails with one clear line on files it cannot use."""

from __future__ import annotations

import json
import math

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from tests.analysis.helpers import png_size, run_cli

pytestmark = pytest.mark.timeout(120)

CONTRACT_KEYS = ("profile", "estimator", "phases", "overall", "baseline_classroom")


def assert_same_numbers(a, b, where="summary"):
    """Recursive equality, floats to 1e-9 relative (the same computation must give the same bits)."""
    if isinstance(a, dict):
        assert set(a) == set(b), f"{where}: keys {sorted(set(a) ^ set(b))}"
        for k in a:
            assert_same_numbers(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_numbers(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and isinstance(b, (int, float)):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-18) or (math.isnan(a) and math.isnan(b)), \
            f"{where}: {a} != {b}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


@pytest.fixture(scope="module")
def analyzed(demo_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("analyzed")
    import subprocess
    import sys

    # a subprocess, as a user runs it (the demo summary was made by another process too)
    proc = subprocess.run([sys.executable, "-m", "xsarm_twist.cli", "analyze", str(demo_run / "run.mcap"),
                           "--out", str(out), "--no-report", "--json"], capture_output=True, text=True, timeout=100)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), out


def test_reproduces_the_demos_summary(demo_run, analyzed):
    summary, out = analyzed
    demo = json.loads((demo_run / "summary.json").read_text())
    for key in CONTRACT_KEYS + ("improvement_over_classroom", "qdot_source"):
        assert_same_numbers(summary[key], demo[key], key)
    # "before": the monitor compares from the first joint states, while the commander still reads the
    # arm's mode and registers (a few tens of ms) before its first command
    assert [p["name"] for p in summary["phases"]] == ["before", "stretch", "freeze", "dance", "freeze_end", "after"]
    assert json.loads((out / "summary.json").read_text())["overall"] == summary["overall"]


def test_estimators_block_and_timing(analyzed):
    summary, _ = analyzed
    est = summary["estimators"]
    assert list(est) == ["log_midpoint", "midpoint_inverse", "central", "classroom", "classroom_timer"]
    assert_same_numbers({k: v for k, v in est["log_midpoint"].items() if k != "description"}, summary["overall"])
    b = {k: v for k, v in summary["baseline_classroom"].items() if k != "phases"}
    assert_same_numbers({k: v for k, v in est["classroom_timer"].items() if k != "description"}, b)
    # on the same messages the second-order estimators beat the first-order classroom formula
    assert est["log_midpoint"]["rms_error_angular"] < 0.2 * est["classroom"]["rms_error_angular"]
    assert est["classroom"]["rms_error_angular"] < est["classroom_timer"]["rms_error_angular"]
    t = summary["timing"]
    assert t["joint_states"]["rate_hz"] == pytest.approx(100.0, rel=0.02)  # the hardware profile's rate
    assert t["tf"]["rate_hz"] <= 20.5  # robot_state_publisher's 20 Hz cap
    assert t["velocity_ramp"]["ramp_s"] == pytest.approx(0.3, abs=0.03)  # profile_acceleration 300 ms
    assert set(summary["qdot_sources"]) >= {"estimator", "positions", "measured"}
    assert summary["warnings"] == [] and summary["truncated"] is False


def test_table_report_and_animation(demo_run, tmp_path, capsys):
    code, out, err = run_cli(capsys, "analyze", demo_run / "run.mcap", "--out", tmp_path, "--animation",
                             "--animation-frames", 4)
    assert code == 0, err
    assert "overall" in out and "every estimator on the same messages" in out and "classroom_timer" in out
    assert "reading" in err and "replaying every estimator" in err  # progress on stderr
    html = (tmp_path / "report.html").read_text()
    assert html.count('src="data:image/gif;base64,') == 1
    for name in ("twist", "error", "contributions", "manipulability", "sweep"):
        assert png_size((tmp_path / f"{name}.png").read_bytes()) == (1200, 800)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["report"] == str(tmp_path / "report.html") and s["animation"] == str(tmp_path / "animation.gif")


def _rewrite(src, dst, keep_topics, metadata=True):
    """Copy an MCAP file keeping only some topics (e.g. what `ros2 bag record` of the real stack holds)."""
    with open(src, "rb") as f_in, open(dst, "wb") as f_out:
        reader = make_reader(f_in)
        w = Writer(f_out)
        w.start(profile="ros2", library="test rewrite")
        if metadata:
            for m in reader.iter_metadata():
                w.add_metadata(m.name, m.metadata)
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages():
            if channel.topic not in keep_topics:
                continue
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                          schemas[schema.id], channel.metadata)
            w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        w.finish()


def test_a_bag_of_the_real_stack_topics_only(demo_run, tmp_path, capsys):
    bag = tmp_path / "rosbag2_0.mcap"
    _rewrite(demo_run / "run.mcap", bag, {"/px100/joint_states", "/tf", "/tf_static"}, metadata=False)
    code, out, err = run_cli(capsys, "analyze", bag, "--out", tmp_path / "a", "--no-report", "--json")
    assert code == 0, err
    s = json.loads(out)
    assert s["estimator"] == "log_midpoint" and s["qdot_source"] == "positions" and s["profile"] == "unknown"
    assert [p["name"] for p in s["phases"]] == ["all"]
    assert s["overall"]["samples"] > 150 and s["overall"]["relative_error_angular"] < 0.01


def test_without_tf_static_says_so(demo_run, tmp_path, capsys):
    bag = tmp_path / "no_static.mcap"
    _rewrite(demo_run / "run.mcap", bag, {"/px100/joint_states", "/tf"})
    code, out, err = run_cli(capsys, "analyze", bag, "--out", tmp_path / "a", "--no-report")
    assert code == 1 and out == ""
    line = err.strip().splitlines()[-1]
    assert line.startswith("xsarm-twist analyze: error: ") and str(bag) in line and "/tf_static" in line


def test_truncated_recording_is_analysed_with_a_warning(demo_run, tmp_path, capsys):
    data = (demo_run / "run.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    code, out, err = run_cli(capsys, "analyze", cut, "--out", tmp_path / "a", "--no-report", "--json")
    assert code == 0, err
    warnings = [ln for ln in err.splitlines() if "warning:" in ln]
    assert len(warnings) == 1 and str(cut) in warnings[0] and "truncated" in warnings[0]
    s = json.loads(out)
    assert s["truncated"] is True and s["overall"]["samples"] > 0
    # cut before the first message: nothing to analyse, one line naming the file and what is missing
    cut.write_bytes(data[:2000])
    code, out, err = run_cli(capsys, "analyze", cut, "--out", tmp_path / "b")
    assert code == 1 and out == ""
    last = err.strip().splitlines()[-1]
    assert str(cut) in last and "no /px100/joint_states messages" in last and "truncated" in last


@pytest.mark.parametrize("content", [b"", b"hello, not an mcap file\n", b"\x89PNG\r\n\x1a\n" + bytes(100)])
def test_not_an_mcap_file(tmp_path, capsys, content):
    f = tmp_path / "run.mcap"
    f.write_bytes(content)
    code, out, err = run_cli(capsys, "analyze", f, "--out", tmp_path / "a")
    assert code == 1 and out == ""
    errors = [ln for ln in err.splitlines() if "error:" in ln]
    assert len(errors) == 1 and str(f) in errors[0] and "not an MCAP file" in errors[0]


def test_missing_file_and_usage_errors(tmp_path, capsys):
    code, _, err = run_cli(capsys, "analyze", tmp_path / "nope.mcap")
    assert code == 2 and f"{tmp_path / 'nope.mcap'}: no such file" in err and err.count("\n") == 1
    code, _, err = run_cli(capsys, "analyze")
    assert code == 2 and "required" in err and err.count("\n") == 1
    code, _, err = run_cli(capsys, "analyze", tmp_path / "x.mcap", "--estimator", "bogus")
    assert code == 2 and "invalid choice" in err
    code, _, err = run_cli(capsys, "analyze", tmp_path / "x.mcap", "--animation-frames", 500)
    assert code == 2 and "2..120" in err


def test_measured_qdot_without_velocities_is_refused(demo_run):
    import dataclasses

    from xsarm_twist.analysis.analyze import analyze_recording
    from xsarm_twist.analysis.recording import read_recording

    rec = read_recording(demo_run / "run.mcap")
    rec.joint_states = dataclasses.replace(rec.joint_states, velocity=None)  # as from the Interbotix simulator
    with pytest.raises(ValueError, match="carry no velocities"):
        analyze_recording(rec, qdot_source="measured")
    s = analyze_recording(rec).summary  # positions need none
    assert s["overall"]["samples"] > 150 and set(s["qdot_sources"]) == {"estimator", "positions"}


def test_a_bag_folder_is_analysed_like_its_mcap(demo_run, analyzed, capsys, tmp_path):
    """The demo's folder is a rosbag2 bag: analyze opens it (metadata.yaml → run.mcap)."""
    assert (demo_run / "metadata.yaml").is_file()
    code, out, err = run_cli(capsys, "analyze", demo_run, "--out", tmp_path, "--no-report", "--json")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["bag"] == str(demo_run)
    for key in CONTRACT_KEYS:
        assert_same_numbers(summary[key], analyzed[0][key], key)


def test_several_runs_give_one_row_each_and_a_pooled_aggregate(demo_run, capsys, tmp_path):
    code, out, err = run_cli(capsys, "analyze", demo_run, demo_run / "run.mcap", "--out", tmp_path, "--no-report",
                             "--json")
    assert code == 0, err
    result = json.loads(out)
    assert json.loads((tmp_path / "runs.json").read_text()) == result
    rows = result["runs"]
    assert len(rows) == 2 and len({r["out"] for r in rows}) == 2
    demo = json.loads((demo_run / "summary.json").read_text())
    for r in rows:
        assert_same_numbers(r["overall"], demo["overall"], "overall")
        assert (tmp_path / r["out"].split("/")[-1] / "summary.json").is_file()
    # the same run twice: twice the comparisons, the same RMS and relative errors
    agg = result["aggregate"]
    assert agg["samples"] == 2 * demo["overall"]["samples"] and agg["runs"] == 2
    for k in ("rms_error_angular", "rms_error_linear", "relative_error_angular", "relative_error_linear"):
        assert math.isclose(agg[k], demo["overall"][k], rel_tol=1e-12)
    assert math.isclose(result["aggregate_classroom_timer"]["relative_error_linear"],
                        demo["baseline_classroom"]["relative_error_linear"], rel_tol=1e-12)
    code, out, err = run_cli(capsys, "analyze", demo_run, demo_run, "--out", tmp_path / "t", "--no-report")
    assert code == 0, err
    lines = out.splitlines()
    assert sum(line.startswith(demo_run.name) for line in lines) == 2
    assert any(line.startswith("all runs (pooled)") for line in lines)


def test_several_runs_with_one_unreadable(demo_run, capsys, tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not mcap")
    code, out, err = run_cli(capsys, "analyze", demo_run, bad, "--out", tmp_path / "o", "--no-report")
    assert code == 1
    assert "not an MCAP file" in err and "1 of the 2 runs could not be analysed" in err
    assert "all runs (pooled)" in out and "Traceback" not in err
    code, out, err = run_cli(capsys, "analyze", tmp_path / "nothing-here", "--no-report")
    assert code == 2 and out == "" and err.count("\n") == 1 and "no such file or folder" in err  # a wrong argument


# ------------------------------------------------------------------------------ a report that fails
def test_a_figure_that_fails_leaves_the_summary_and_names_the_figure(demo_run, tmp_path, capsys, monkeypatch):
    from xsarm_twist.analysis import plots

    def broken(*args, **kwargs):
        raise RuntimeError("no canvas today")

    monkeypatch.setattr(plots, "plot_errors", broken)
    code, _, err = run_cli(capsys, "analyze", demo_run / "run.mcap", "--out", tmp_path)
    assert code == 1
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert lines == [f"xsarm-twist analyze: error: the report failed in figure error.png: RuntimeError: no canvas "
                     f"today ({tmp_path / 'summary.json'} is written)"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert {"phases", "overall", "estimators"} <= set(summary) and "report" not in summary
    assert not (tmp_path / "report.html").exists()


def test_a_section_that_fails_is_named(demo_run, tmp_path, capsys, monkeypatch):
    from xsarm_twist.analysis import report

    real = report._context

    def without_topics(*args, **kwargs):  # a section's variable missing: StrictUndefined raises
        ctx = real(*args, **kwargs)
        del ctx["topics"]
        return ctx

    monkeypatch.setattr(report, "_context", without_topics)
    (tmp_path / "report.html").write_text("an earlier run's report")
    code, _, err = run_cli(capsys, "analyze", demo_run / "run.mcap", "--out", tmp_path)
    assert code == 1
    assert "the report failed in section 'Engineering choices': UndefinedError: 'topics' is undefined" in err
    assert len([ln for ln in err.splitlines() if "error" in ln]) == 1
    assert (tmp_path / "summary.json").is_file()
    assert not (tmp_path / "report.html").exists()  # neither a half-written one nor the earlier one


@pytest.mark.timeout(400)  # three analyses with their reports
def test_a_reused_folder_holds_only_this_runs_figures(demo_run, circle_run, tmp_path, capsys):
    circle, _ = circle_run
    assert run_cli(capsys, "analyze", circle, "--out", tmp_path)[0] == 0
    assert (tmp_path / "twist_path.png").is_file() and (tmp_path / "twist_velocity.png").is_file()
    assert run_cli(capsys, "analyze", demo_run, "--out", tmp_path)[0] == 0  # the handout: no twist segments
    assert not (tmp_path / "twist_path.png").exists() and not (tmp_path / "twist_velocity.png").exists()
    assert (tmp_path / "report.html").is_file() and (tmp_path / "twist.png").is_file()
    assert run_cli(capsys, "analyze", circle, "--out", tmp_path, "--no-report")[0] == 0
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["summary.json"]  # no report of the run before beside this run's summary
