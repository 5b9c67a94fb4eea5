"""Fitted scikit-learn estimators kept by an encoder are saved without pickle, and an
encoder file that names anything else, or smuggles a pickle, is refused."""

from __future__ import annotations

import json
import pickle
import warnings
from typing import ClassVar

import numpy as np
import pytest
from sklearn.cluster import KMeans
from sklearn.decomposition import PCA
from sklearn.mixture import GaussianMixture
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from lfbd.encoders import Encoder, MeasureSpace
from lfbd.registry import _plugins as plugins
from lfbd.store._encoder_files import EncoderFileError, load_encoder, save_encoder
from lfbd.trajectories import check_trajectories

_ESTIMATORS = {
    "kmeans": lambda: KMeans(n_clusters=4, n_init=2, random_state=0),
    "mixture": lambda: GaussianMixture(n_components=3, random_state=0),
    "pca": lambda: PCA(n_components=2),
    "scaler": StandardScaler,
    "pipeline": lambda: make_pipeline(StandardScaler(), PCA(n_components=2)),
}


class HoldsAnEstimator(Encoder):
    """Codes from a fitted scikit-learn estimator kept as ``estimator_``, with no
    persistence code of its own."""

    score_label: ClassVar[str] = "mean of the first output"

    def __init__(self, *, kind: str = "kmeans") -> None:
        self.kind = kind

    def fit(self, demos) -> HoldsAnEstimator:
        batch = check_trajectories(demos, what="demonstrations")
        self.estimator_ = _ESTIMATORS[self.kind]().fit(batch.states)
        self.state_dim_ = batch.state_dim
        return self

    def _outputs(self, states: np.ndarray) -> np.ndarray:
        estimator = self.estimator_
        if hasattr(estimator, "predict_proba"):
            return estimator.predict_proba(states)
        return estimator.transform(states)

    def encode_and_score(self, trajectories) -> tuple[np.ndarray, np.ndarray]:
        batch = check_trajectories(trajectories, self.state_dim_, what="trajectories")
        outputs = self._outputs(batch.states)
        starts = batch.offsets[:-1]
        codes = np.add.reduceat(outputs, starts, axis=0) / batch.lengths[:, None]
        return codes, codes[:, 0]

    @property
    def measure_space(self) -> MeasureSpace:
        width = self._outputs(np.zeros((1, self.state_dim_))).shape[1]
        return MeasureSpace(low=np.full(width, -10.0), high=np.full(width, 10.0))

    def distance(self, z_a: np.ndarray, z_b: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.asarray(z_a) - np.asarray(z_b), axis=-1)


@pytest.fixture(autouse=True)
def registered():
    plugins.register("encoders", "holds-an-estimator", HoldsAnEstimator)
    yield
    plugins.unregister("encoders", "holds-an-estimator")


@pytest.fixture(scope="module")
def demos():
    rng = np.random.default_rng(0)
    return [rng.normal(size=(30, 3)) + shift for shift in (0.0, 2.0, -2.0)]


@pytest.mark.parametrize("kind", sorted(_ESTIMATORS))
def test_an_estimator_survives_a_run_folder(kind, demos, tmp_path):
    encoder = HoldsAnEstimator(kind=kind).fit(demos)
    save_encoder(encoder, "holds-an-estimator", tmp_path)
    assert "__lfbd_estimator__" in (tmp_path / "encoder.json").read_text()
    back = load_encoder(tmp_path)
    assert type(back.estimator_) is type(encoder.estimator_)
    codes, score = encoder.encode_and_score(demos)
    codes_back, score_back = back.encode_and_score(demos)
    np.testing.assert_array_equal(codes, codes_back)
    np.testing.assert_array_equal(score, score_back)


def _saved(tmp_path, demos) -> dict:
    save_encoder(HoldsAnEstimator().fit(demos), "holds-an-estimator", tmp_path)
    return json.loads((tmp_path / "encoder.json").read_text())


def _write(tmp_path, header: dict) -> None:
    (tmp_path / "encoder.json").write_text(json.dumps(header))


@pytest.mark.parametrize(
    "name",
    [
        "os.system",
        "subprocess.Popen",
        "builtins.eval",
        "sklearn.utils._testing.MinimalClassifier",  # a private module
        "sklearn.utils.Bunch",  # public, but not an estimator
        "sklearn.cluster.not_a_class",
        "sklearn.cluster.KMeans; import os",
    ],
)
def test_a_file_naming_another_class_is_refused(name, demos, tmp_path):
    header = _saved(tmp_path, demos)
    header["state"]["estimator_"]["__lfbd_estimator__"] = name
    _write(tmp_path, header)
    with pytest.raises(EncoderFileError, match=r"encoder\.json") as error:
        load_encoder(tmp_path)
    assert "scikit-learn" in str(error.value)


@pytest.mark.parametrize("attribute", ["__class__", "__dict__", "not an identifier"])
def test_a_file_setting_a_special_attribute_is_refused(attribute, demos, tmp_path):
    header = _saved(tmp_path, demos)
    header["state"]["estimator_"]["state"][attribute] = 1
    _write(tmp_path, header)
    with pytest.raises(EncoderFileError, match="not an attribute name"):
        load_encoder(tmp_path)


def test_a_missing_array_is_named(demos, tmp_path):
    header = _saved(tmp_path, demos)
    header["state"]["estimator_"]["state"]["cluster_centers_"] = {
        "__lfbd_array__": "estimator_.elsewhere"
    }
    _write(tmp_path, header)
    with pytest.raises(EncoderFileError, match=r"estimator_\.elsewhere"):
        load_encoder(tmp_path)


def test_a_pickle_smuggled_into_the_arrays_is_never_loaded(demos, tmp_path):
    _saved(tmp_path, demos)
    ran = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (open, (str(ran), "w"))

    with np.load(tmp_path / "encoder.npz") as npz:
        arrays = {key: npz[key] for key in npz.files}
    arrays["estimator_.cluster_centers_"] = np.array([Payload()], dtype=object)
    np.savez(tmp_path / "encoder.npz", **arrays)
    assert b"ran" in pickle.dumps(Payload())  # the payload is a real one
    with pytest.raises(EncoderFileError, match=r"not a plain \.npz"):
        load_encoder(tmp_path)
    assert not ran.exists()


def test_another_scikit_learn_version_is_warned_of(demos, tmp_path):
    header = _saved(tmp_path, demos)
    header["state"]["estimator_"]["sklearn_version"] = "0.1"
    _write(tmp_path, header)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_encoder(tmp_path)
    assert any("scikit-learn 0.1" in str(w.message) for w in caught)


def test_an_estimator_outside_scikit_learn_is_named_with_the_fix(demos):
    class OwnScaler(StandardScaler):
        pass

    encoder = HoldsAnEstimator().fit(demos)
    encoder.estimator_ = OwnScaler().fit(np.concatenate(demos))
    with pytest.raises(TypeError, match="no public scikit-learn module") as error:
        encoder.get_state()
    assert "HoldsAnEstimator.estimator_" in str(error.value)
    assert "override get_state() and set_state()" in str(error.value)
