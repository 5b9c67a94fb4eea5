"""Saving an encoder: its state is checked to survive a save and a load before a run
searches, and a run whose encoder would not is refused with nothing computed."""

from __future__ import annotations

import pytest
from sklearn.cluster import KMeans

from lfbd.cli._main import main
from lfbd.encoders import GMMTopMEncoder
from lfbd.envs import PlanningEnvironment
from lfbd.registry import _plugins as plugins
from lfbd.store._encoder_files import EncoderStateError, check_round_trip
from lfbd_kmeans import KMeansTopMEncoder


class KeepsAScorer(KMeansTopMEncoder):
    """An encoder that keeps something no plain format holds: a function."""

    def fit(self, demos):
        super().fit(demos)
        self.scorer_ = lambda states: states.sum()
        return self


class ForgetsItsCentres(KMeansTopMEncoder):
    """An encoder whose set_state loses part of what fit learned."""

    def set_state(self, meta, arrays):
        super().set_state(meta, arrays)
        self.kmeans_.cluster_centers_ = self.kmeans_.cluster_centers_[::-1].copy()
        return self


@pytest.fixture(scope="module")
def demos():
    return PlanningEnvironment().demos()


def test_a_built_in_survives_the_round_trip(demos):
    check_round_trip(GMMTopMEncoder(n_components=6, m=3).fit(demos), "gmm-topm", demos)


def test_a_fitted_scikit_learn_estimator_needs_no_persistence_code(demos):
    encoder = KMeansTopMEncoder(n_clusters=8, m=3).fit(demos)
    assert isinstance(encoder.kmeans_, KMeans)
    check_round_trip(encoder, "kmeans-topm", demos)


def test_an_unsaveable_attribute_is_named_with_its_fix(demos):
    encoder = KeepsAScorer(n_clusters=8, m=3).fit(demos)
    with pytest.raises(EncoderStateError) as error:
        check_round_trip(encoder, "keeps-a-scorer", demos)
    message = str(error.value)
    assert "'keeps-a-scorer'" in message and "lost after the search" in message
    assert "scorer_" in message and "function" in message
    assert "get_state" in message


def test_a_state_that_comes_back_different_is_refused(demos):
    encoder = ForgetsItsCentres(n_clusters=8, m=3).fit(demos)
    with pytest.raises(EncoderStateError, match="once its state is saved and read"):
        check_round_trip(encoder, "forgets", demos)


def test_the_run_is_refused_before_its_search_and_leaves_no_folder(tmp_path, capsys):
    plugins.register("encoders", "keeps-a-scorer", KeepsAScorer)
    try:
        out = tmp_path / "run"
        sets = ["encoder.name=keeps-a-scorer", "encoder.m=3", "encoder.n_clusters=8"]
        code = main(
            [
                "run",
                "planning-multimodal",
                "--out",
                str(out),
                "--no-progress",
                *(token for key in sets for token in ("--set", key)),
            ]
        )
    finally:
        plugins.unregister("encoders", "keeps-a-scorer")
    err = capsys.readouterr().err
    assert code == 2
    assert "lost after the search" in err and "scorer_" in err
    assert "Traceback" not in err
    assert not out.exists()
