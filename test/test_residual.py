"""The residual network's TorchScript file: same numbers as in memory, and refused when wrong."""

from __future__ import annotations

import dataclasses
import json
import zipfile

import numpy as np
import pytest
import torch
from raising_residual import RaisingResidual

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.features import FEATURE_NAMES, N_FEATURES
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.residual import (
    FORMAT_VERSION,
    METADATA_ENTRY,
    ResidualModel,
    ResidualNet,
    fit_scaling,
    load_residual,
    model_metadata,
    save_residual,
    to_bytes,
)
from dosoc_ros.files import FileFormatError
from dosoc_ros.training.residual_settings import ResidualSettings

PAPER = ResidualSettings()


@pytest.fixture(scope="module")
def features():
    """DO-EKF features of three synthetic scenarios (theta0 filter), ``(3, 900, 14)``."""
    batch = SequenceBatch.from_records(synthetic.make_scenarios([0, 1, 2]))
    return Pipeline(synthetic.estimator_profile(), FilterConfig()).run(batch).features


def make_net(features, window=PAPER.window, seed=0, hidden=PAPER.hidden, clip=PAPER.clip):
    torch.manual_seed(seed)
    net = ResidualNet(*fit_scaling(features), window, clip, hidden, PAPER.layers, PAPER.head)
    return net.eval()


def windows_of(features, window, n=64, seed=0):
    rng = np.random.default_rng(seed)
    seq = rng.integers(features.shape[0], size=n)
    end = rng.integers(window - 1, features.shape[1], size=n)
    return np.stack([features[s, e - window + 1 : e + 1] for s, e in zip(seq, end, strict=True)])


def test_saved_model_gives_the_in_memory_corrections(tmp_path, features):
    net = make_net(features)
    windows = windows_of(features, net.window)
    in_memory = ResidualModel(net, model_metadata(net)).correct(windows)
    path = save_residual(tmp_path / "residual.pt", net, training={"note": "test"})
    loaded = load_residual(path)
    np.testing.assert_array_equal(loaded.correct(windows), in_memory)
    assert loaded.window == 100 and loaded.clip == 0.03
    assert loaded.metadata["feature_names"] == list(FEATURE_NAMES)
    assert loaded.metadata["training"] == {"note": "test"}
    assert loaded.n_parameters == net.n_trainable() == net.architecture()["trainable_parameters"]
    assert in_memory.dtype == np.float64 and in_memory.shape == (len(windows),)
    assert np.ptp(in_memory) > 0.0


def test_feature_scaling_travels_inside_the_file(tmp_path, features):
    net = make_net(features)
    mean, std = fit_scaling(features)
    loaded = load_residual(save_residual(tmp_path / "m.pt", net))
    np.testing.assert_allclose(loaded.module.feature_mean.numpy(), mean, rtol=1e-6)
    np.testing.assert_allclose(loaded.module.feature_scale.numpy(), 1.0 / std, rtol=1e-5)
    shifted = ResidualNet(mean + std, std, net.window, net.clip, PAPER.hidden, PAPER.layers, PAPER.head)
    shifted.load_state_dict(
        {k: v for k, v in net.state_dict().items() if not k.startswith("feature_")}, strict=False
    )
    windows = windows_of(features, net.window, n=8)
    assert not np.allclose(
        ResidualModel(shifted.eval(), model_metadata(shifted)).correct(windows), loaded.correct(windows)
    )


def test_corrections_stay_within_the_clip_bound(features):
    net = make_net(features, clip=0.01)
    with torch.no_grad():
        for p in net.head.parameters():
            p.mul_(50.0)
    wild = windows_of(features, net.window, n=16) * np.linspace(-100, 100, 16)[:, None, None]
    out = ResidualModel(net, model_metadata(net)).correct(wild)
    assert np.all(np.abs(out) <= 0.01) and np.max(np.abs(out)) > 0.009


def test_correct_refuses_a_window_of_the_wrong_shape(features):
    net = make_net(features)
    model = ResidualModel(net, model_metadata(net))
    with pytest.raises(ValueError, match=r"\(n, 100, 14\)"):
        model.correct(np.zeros((2, 50, N_FEATURES)))


def write_with_metadata(path, net, **changes):
    meta = {**model_metadata(net), **changes}
    path.write_bytes(to_bytes(net, metadata=meta))
    return path


def test_another_format_version_is_refused(tmp_path, features):
    path = write_with_metadata(tmp_path / "v2.pt", make_net(features), format_version=2)
    with pytest.raises(FileFormatError, match=r"v2\.pt: format version 2, this dosoc_ros reads version 1"):
        load_residual(path)


def test_a_feature_list_mismatch_is_refused(tmp_path, features):
    names = list(FEATURE_NAMES)
    names[0], names[1] = names[1], names[0]
    path = write_with_metadata(tmp_path / "feat.pt", make_net(features), feature_names=names)
    with pytest.raises(FileFormatError, match=r"feat\.pt: feature list .* differs"):
        load_residual(path)


NO_VOLTAGE_LEVEL = ("current_a", "soh", "discharged_ah", "soc_do", "dv_dt_v_per_s")


def subset_net(features, used=NO_VOLTAGE_LEVEL):
    torch.manual_seed(0)
    return ResidualNet(
        *fit_scaling(features), PAPER.window, PAPER.clip, 8, 1, (16,), used_features=used
    ).eval()


def test_a_network_on_a_feature_subset_ignores_the_other_features(tmp_path, features):
    net = subset_net(features, used=tuple(reversed(NO_VOLTAGE_LEVEL)))
    assert net.used_features == [n for n in FEATURE_NAMES if n in NO_VOLTAGE_LEVEL]
    loaded = load_residual(save_residual(tmp_path / "subset.pt", net))
    assert loaded.metadata["used_features"] == net.used_features
    windows = windows_of(features, net.window, n=16)
    unused = [i for i, n in enumerate(FEATURE_NAMES) if n not in NO_VOLTAGE_LEVEL]
    disturbed = windows.copy()
    disturbed[..., unused] += np.random.default_rng(1).normal(0.0, 5.0, disturbed[..., unused].shape)
    np.testing.assert_array_equal(loaded.correct(disturbed), loaded.correct(windows))
    used = FEATURE_NAMES.index("soc_do")
    disturbed[..., used] += 0.2
    assert not np.allclose(loaded.correct(disturbed), loaded.correct(windows))


def test_unknown_or_contradicting_used_features_are_refused(tmp_path, features):
    with pytest.raises(ValueError, match=r"unknown feature\(s\) \['voltage'\]"):
        subset_net(features, used=("voltage", "soc_do"))
    path = write_with_metadata(tmp_path / "u.pt", subset_net(features), used_features=["soc_do"])
    with pytest.raises(FileFormatError, match=r"u\.pt: metadata says used_features=\['soc_do'\]"):
        load_residual(path)
    path = write_with_metadata(tmp_path / "x.pt", subset_net(features), used_features=["volts"])
    with pytest.raises(FileFormatError, match=r"x\.pt: used features \['volts'\] are not"):
        load_residual(path)


def test_metadata_that_contradicts_the_module_is_refused(tmp_path, features):
    path = write_with_metadata(tmp_path / "w.pt", make_net(features), window=80)
    with pytest.raises(
        FileFormatError, match=r"w\.pt: metadata says window=80 but the scripted module has 100"
    ):
        load_residual(path)


def test_a_truncated_file_is_refused(tmp_path, features):
    data = to_bytes(make_net(features))
    for cut in (len(data) // 2, len(data) - 10):
        path = tmp_path / f"cut{cut}.pt"
        path.write_bytes(data[:cut])
        with pytest.raises(FileFormatError, match=rf"cut{cut}\.pt: not a"):
            load_residual(path)


@pytest.mark.filterwarnings("ignore:`torch.jit:DeprecationWarning")
def test_files_that_are_not_dosoc_torchscript_models_are_refused(tmp_path, features):
    text = tmp_path / "notes.pt"
    text.write_text("not a model\n")
    with pytest.raises(FileFormatError, match=r"notes\.pt: not a TorchScript archive"):
        load_residual(text)
    pickled = tmp_path / "state.pt"
    torch.save(make_net(features).state_dict(), pickled)
    with pytest.raises(FileFormatError, match=r"state\.pt: not a readable TorchScript file"):
        load_residual(pickled)
    foreign = tmp_path / "linear.pt"
    torch.jit.save(torch.jit.script(torch.nn.Linear(14, 1)), str(foreign))
    with pytest.raises(FileFormatError, match=rf"linear\.pt: TorchScript file without {METADATA_ENTRY}"):
        load_residual(foreign)
    with pytest.raises(FileFormatError, match=r"missing\.pt: no such file"):
        load_residual(tmp_path / "missing.pt")


def test_the_file_is_one_torchscript_archive_with_json_metadata(tmp_path, features):
    path = save_residual(tmp_path / "m.pt", make_net(features))
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    assert any(n.endswith(f"extra/{METADATA_ENTRY}") for n in names)
    assert any("/code/" in n for n in names)
    assert not list(tmp_path.glob(".m.pt.*"))


def test_pipeline_corrects_only_where_a_full_window_exists(features):
    records = synthetic.make_scenarios([0, 1, 2])
    records = [records[0], _cut(records[1], 40), _cut(records[2], 300)]
    batch = SequenceBatch.from_records(records)
    net = make_net(features, window=50)
    config = FilterConfig()
    out = Pipeline(synthetic.estimator_profile(), config, ResidualModel(net, model_metadata(net))).run(batch)
    full = batch.mask & (np.arange(batch.n_steps) >= 49)[None, :]
    assert np.all(out.correction[~full] == 0.0)
    assert np.all(out.correction[full] != 0.0)
    lo, hi = config.soc_bounds
    np.testing.assert_allclose(out.soc, np.clip(out.ekf.soc + out.correction, lo, hi))
    assert not np.any(out.correction[1])  # the 40-sample record never fills a window


def _cut(record, n):
    fields = ("time_s", "current_a", "voltage_v", "temperature_c", "soc_true")
    return dataclasses.replace(record, **{f: getattr(record, f)[:n] for f in fields})


def test_online_estimator_gives_the_offline_corrections(features):
    record = synthetic.make_scenarios([3])[0]
    batch = SequenceBatch.from_records([record])
    net = make_net(features, window=30)
    pipeline = Pipeline(
        synthetic.estimator_profile(), FilterConfig(), ResidualModel(net, model_metadata(net))
    )
    offline = pipeline.run(batch)
    online = pipeline.online(1)
    online.start_record(np.array([True]), _soc0(pipeline, batch))
    dt = batch.dt_s
    corrections = [
        online.step(
            batch.current_a[:, k], batch.voltage_v[:, k], batch.temperature_c[:, k], dt[:, k], batch.soh
        ).correction[0]
        for k in range(300)
    ]
    np.testing.assert_allclose(corrections, offline.correction[0, :300], rtol=1e-5, atol=1e-9)


def _soc0(pipeline, batch):
    ekf = pipeline.make_estimator()
    return ekf.initial_soc(batch.voltage_v[:, 0], batch.current_a[:, 0], batch.temperature_c[:, 0], batch.soh)


def test_the_validation_gate_silences_a_network_without_a_validation_gain(features):
    from dosoc_ros.training.train_residual import apply_validation_gate

    windows = windows_of(features, PAPER.window, n=8)
    kept, silenced = subset_net(features), subset_net(features)
    assert np.ptp(ResidualModel(kept, model_metadata(kept)).correct(windows)) > 0.0
    report = {
        "do_ekf_rmse": 0.010,
        "do_ekfres_rmse": 0.008,
        "wilcoxon_p": 0.001,
        "records_improved": 20,
        "n_records": 24,
    }
    decision = apply_validation_gate(kept, report, 0.01, 0.05)
    assert decision["kept"] and decision["validation_gain"] == pytest.approx(0.2)
    inconsistent = apply_validation_gate(subset_net(features), {**report, "wilcoxon_p": 0.4}, 0.01, 0.05)
    assert not inconsistent["kept"]
    decision = apply_validation_gate(silenced, {**report, "do_ekfres_rmse": 0.00995}, 0.01, 0.05)
    assert not decision["kept"]
    np.testing.assert_array_equal(ResidualModel(silenced, model_metadata(silenced)).correct(windows), 0.0)


@pytest.mark.parametrize("threads", [1, 2])
def test_a_whole_run_gives_the_corrections_of_its_windows_one_by_one(features, threads):
    net = make_net(features, window=50)
    mask = np.ones(features.shape[:2], dtype=bool)
    mask[1, 700:] = False  # a shorter record
    model = ResidualModel(net, model_metadata(net), run_threads=threads)
    run = model.correct_run(features, mask)
    seq, end = np.nonzero(mask[:, 49:])
    end = end + 49
    windows = np.stack([features[s, e - 49 : e + 1] for s, e in zip(seq, end, strict=True)])
    np.testing.assert_array_equal(run[seq, end], model.correct(windows))
    assert np.count_nonzero(run) == len(seq) and not run[:, :49].any() and not run[1, 700:].any()


def test_a_model_that_raises_in_the_dry_run_is_refused_by_name(tmp_path):
    meta = {
        "format": "dosoc_ros residual model",
        "format_version": FORMAT_VERSION,
        "feature_names": list(FEATURE_NAMES),
        "used_features": list(FEATURE_NAMES),
        "window": 3,
        "clip": 0.1,
        "training": {},
    }
    path = tmp_path / "raising.pt"
    torch.jit.save(
        torch.jit.script(RaisingResidual()), str(path), _extra_files={METADATA_ENTRY: json.dumps(meta)}
    )
    with pytest.raises(FileFormatError, match=r"dry run .* failed"):
        load_residual(path)
