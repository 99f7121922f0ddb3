"""One door for a dance (issue 10): ``dance --check``, the commander node's pre-flight check,
``singularities`` and the demo's pre-flight give the same verdict on the same dances.

The dances: the shipped ones, one that passes 0.0001 rad from the straight-arm singularity (the
issue's example, which ``--check`` once called safe and the node refused) and one that drives the
shoulder through its lower limit. The node runs against the embedded simulator on a lock-stepped
clock, as in the demo, and is stopped as soon as it has decided.
"""

from __future__ import annotations

import pytest

from tests.ros.helpers import fast_runner, ros_context, run_sim_until
from xsarm_twist.cli import main
from xsarm_twist.commands import demo, singularities
from xsarm_twist.core.dance import DanceRefused, load_dance
from xsarm_twist.resources import data_path
from xsarm_twist.ros.arm_node import ArmSimNode
from xsarm_twist.ros.dance_node import DanceCommanderNode

HEADER = "joints: [waist, shoulder, elbow, wrist_angle]\nsegments:\n"
#: From the sleep pose (elbow 1.5 rad) at -1 rad/s to 0.0001 rad short of the straight arm.
NEAR_SINGULAR = HEADER + "  - {name: reach, duration: 2.7340, velocity: [0, 0, -1.0, 0]}\n"
#: The shoulder from -1.88 rad at -1 rad/s for 0.5 s: through its limit -1.9373 rad.
THROUGH_A_LIMIT = HEADER + "  - {name: slump, duration: 0.5, velocity: [0, -1.0, 0, 0]}\n"
SHIPPED = sorted(data_path("dances").glob("*.yaml"))
CASES = [(p.stem, None, True) for p in SHIPPED] + [
    ("near_singular", NEAR_SINGULAR, False), ("through_a_limit", THROUGH_A_LIMIT, False)]


def _file(tmp_path, name, text):
    if text is None:
        return str(data_path("dances", f"{name}.yaml"))
    p = tmp_path / f"{name}.yaml"
    p.write_text(text)
    return str(p)


def _check_verdict(path, capsys) -> bool:
    code = main(["dance", path, "--check"])
    capsys.readouterr()
    assert code in (0, 2)
    return code == 0


def _singularities_verdict(path) -> bool:
    result, _, _ = singularities.compute(grid=2, dances=[path])
    (entry,) = result["dances"]
    return entry["accepted"]


def _demo_verdict(path) -> bool:
    try:
        demo.preflight(path)
    except DanceRefused:
        return False
    return True


def _node_verdict(path) -> tuple[bool, str | None]:
    """The commander's own check at the first joint state of the simulated arm (hardware profile,
    the demo's), with the dance handed over parsed as the demo does."""
    with ros_context() as ctx, fast_runner(ctx) as runner:
        runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(profile="hardware")))
        node = runner.add(DanceCommanderNode(dance=load_dance(path), **runner.node_kwargs()))
        decided = run_sim_until(runner, lambda: node.prediction is not None or node.refusal is not None,
                                sim_s=10.0, wall_s=60.0)
        assert decided, f"the commander did not decide (state {node.state})"
        assert node.dance.source == path  # the parsed dance itself, not a second reading
        return node.refusal is None, node.refusal


@pytest.mark.timeout(240)
@pytest.mark.parametrize("name, text, safe", CASES, ids=[c[0] for c in CASES])
def test_the_four_doors_give_one_verdict(name, text, safe, tmp_path, capsys):
    path = _file(tmp_path, name, text)
    node_safe, refusal = _node_verdict(path)
    verdicts = {"dance --check": _check_verdict(path, capsys), "node": node_safe,
                "singularities": _singularities_verdict(path), "demo pre-flight": _demo_verdict(path)}
    assert verdicts == dict.fromkeys(verdicts, safe), verdicts
    if name == "near_singular":
        assert "closer to the singularity than the threshold 0.15" in refusal
    if name == "through_a_limit":
        assert "shoulder would go below its lower limit" in refusal


@pytest.mark.timeout(120)
def test_the_node_takes_the_demo_verdict_only_for_the_start_it_was_computed_from():
    """The demo's pre-flight is computed from the pose the simulated arm reports (encoder ticks); the
    node takes it there, and computes its own from any other start (here: the exact sleep pose)."""
    import numpy as np

    from xsarm_twist.core.dance import default_servo
    from xsarm_twist.core.dance.handover import check_start
    from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model

    handed = demo.preflight(None, "hardware")
    model = px100_model()
    exact = check_start(handed.dance, model, SLEEP_POSITIONS, servo=default_servo())
    for checked, taken in ((handed, True), (exact, False)):
        with ros_context() as ctx, fast_runner(ctx) as runner:
            runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(profile="hardware")))
            node = runner.add(DanceCommanderNode(model=model, dance=checked.dance, checked=checked,
                                                 **runner.node_kwargs()))
            assert run_sim_until(runner, lambda n=node: n.prediction is not None or n.refusal is not None,
                                 sim_s=10.0, wall_s=60.0)
            assert node.refusal is None
            assert (node.prediction is checked.verdict.prediction) is taken
            np.testing.assert_array_equal(node.prediction.q[0], handed.verdict.prediction.q[0])
