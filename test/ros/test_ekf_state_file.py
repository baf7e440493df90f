"""A bad EKF state file (out-of-range values, not positive definite, not UTF-8) names itself and
gives a fresh start with a warning in /diagnostics, never a crash; a good one is restored."""

from __future__ import annotations

import pytest
import yaml
from node_helpers import spin_until
from test_ekf_node_faults import Rig, nasa_msgs

pytestmark = pytest.mark.ros


def _edit(data: dict, kind: str) -> None:
    f = data["filter"]
    if kind == "soc_out_of_range":
        f["soc"] = [7.5]
    elif kind == "negative_soc":
        f["soc"] = [-0.2]
    elif kind == "covariance_not_pd":
        f["p00"], f["p01"], f["p11"] = [1e-4], [2e-3], [1e-4]
    elif kind == "zero_covariance":
        f["p00"], f["p01"], f["p11"] = [0.0], [0.0], [0.0]
    elif kind == "soh_implausible":
        data["soh"] = [2.5]


REASONS = {
    "soc_out_of_range": "SOC 7.5 for cell 0, expected within [0, 1]",
    "negative_soc": "SOC -0.2",
    "covariance_not_pd": "not positive definite",
    "zero_covariance": "not positive definite",
    "soh_implausible": "SOH 2.5 for cell 0, expected in (0, 2]",
    "not_utf8": "not UTF-8 text",
}


@pytest.mark.parametrize("kind", sorted(REASONS))
def test_bad_state_file_gives_a_named_fresh_start(ros_context, tmp_path, kind):
    state_file = tmp_path / "ekf_state.yaml"
    first = Rig(ros_context, state_file=str(state_file))
    first.feed(nasa_msgs(10), 10)
    first.close()  # saves a valid state
    if kind == "not_utf8":
        state_file.write_bytes(b"version: 1\nfilter: \xff\xfe\x00 soc\n")
    else:
        data = yaml.safe_load(state_file.read_text())
        _edit(data, kind)
        state_file.write_text(yaml.safe_dump(data))
    rig = Rig(ros_context, state_file=str(state_file))
    note = rig.ekf.state_note
    assert note.startswith("fresh start") and str(state_file) in note and REASONS[kind] in note
    assert rig.ekf.stream.record_index[0] == -1
    assert spin_until(rig.executor, lambda: rig.diags)
    values = {kv.key: kv.value for kv in rig.diags[-1].values}
    assert values["state"] == note
    out = rig.feed(nasa_msgs(3), 3)  # and the node filters from scratch
    assert out[-1]["record_index"][0] == 0
    rig.close()


def test_good_state_file_is_restored(ros_context, tmp_path):
    state_file = tmp_path / "ekf_state.yaml"
    first = Rig(ros_context, state_file=str(state_file))
    first.feed(nasa_msgs(10), 10)
    first.close()
    rig = Rig(ros_context, state_file=str(state_file))
    assert rig.ekf.state_note.startswith("restored")
    rig.close()
