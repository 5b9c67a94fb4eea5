"""Conformance checks for plugins, in the manner of scikit-learn's ``check_estimator``.

Each ``*_checks`` function returns the named checks of one plugin group; the matching
``check_*`` runs them all and raises [`ConformanceError`][lfbd.testing.ConformanceError]
naming the first broken promise and what to fix.
[`parametrize_with_checks()`][lfbd.testing.parametrize_with_checks] turns them into one
pytest case per (plugin, check):

```python
from lfbd.testing import check_encoder, check_environment, parametrize_with_checks

check_environment("planning")                       # a registry name or an instance
check_encoder(MyEncoder(n_clusters=8), demos)

@parametrize_with_checks([environment_checks("mything")])
def test_conformance(check):
    check()
```

Every check is also a top-level function of its group's module, named for its
promise (``lfbd.testing.encoders.check_deterministic(case)``, as scikit-learn's
``check_*`` functions of ``sklearn.utils.estimator_checks``):

- [`lfbd.testing.environments`][lfbd.testing.environments]: parameter bounds, rollout
  shapes and dtypes, determinism under the given seeds, batch-split invariance,
  demonstrations where it ships some, bad parameters refused, rebuild from the spec;
- [`lfbd.testing.encoders`][lfbd.testing.encoders]: ``NotFittedError`` before ``fit``,
  ``fit`` returns self, code shapes, codes inside ``measure_space``, determinism,
  batch-split invariance, the save/load round trip without pickle, distances, wrong
  state dimension refused;
- [`lfbd.testing.archives`][lfbd.testing.archives]: a ribs archive, add and retrieve, a
  failed add changes nothing, ``clear`` during iteration raises, ``index_of_single``
  agrees with ``index_of``;
- [`lfbd.testing.emitters`][lfbd.testing.emitters]: ``ask`` within the bounds;
- [`lfbd.testing.evaluators`][lfbd.testing.evaluators]: the environment's own
  rollouts, in order;
- [`lfbd.testing.callbacks`][lfbd.testing.callbacks]: hooks called in a real run.

[`plugin_checks()`][lfbd.testing.plugins.plugin_checks] gives the checks of an installed
plugin by group and name, as ``lfbd plugins check NAME`` runs them.
"""

from lfbd.testing._base import Check, ConformanceError, parametrize_with_checks
from lfbd.testing.archives import archive_factory_checks, check_archive_factory
from lfbd.testing.callbacks import callback_checks, check_callback
from lfbd.testing.emitters import check_emitter_factory, emitter_factory_checks
from lfbd.testing.encoders import check_encoder, encoder_checks
from lfbd.testing.environments import check_environment, environment_checks
from lfbd.testing.evaluators import check_evaluator, evaluator_checks
from lfbd.testing.plugins import CHECKED_GROUPS, plugin_checks

__all__ = [
    "CHECKED_GROUPS",
    "Check",
    "ConformanceError",
    "archive_factory_checks",
    "callback_checks",
    "check_archive_factory",
    "check_callback",
    "check_emitter_factory",
    "check_encoder",
    "check_environment",
    "check_evaluator",
    "emitter_factory_checks",
    "encoder_checks",
    "environment_checks",
    "evaluator_checks",
    "parametrize_with_checks",
    "plugin_checks",
]
