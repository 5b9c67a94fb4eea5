"""Fitted scikit-learn estimators as plain data (JSON values plus named arrays), so
that an encoder can keep one as a fitted attribute and still be saved without pickle.

An estimator becomes ``{"__lfbd_estimator__": "sklearn.cluster.KMeans",
"sklearn_version": ..., "state": {attribute: value}}``: every attribute of the
estimator (hyper-parameters and what ``fit`` learned, private ones included, as
pickle would keep them), each a JSON value, ``{"__lfbd_array__": key}`` for a numeric
array stored under ``key`` beside it, ``{"__lfbd_tuple__": [...]}`` for a tuple, or
another estimator. Reading it back builds only a class that a *public* module of
scikit-learn defines and that derives from ``BaseEstimator``, without calling its
``__init__`` (as unpickling would not): a file can name no other class, and no value
in it is ever called or imported.
"""

from __future__ import annotations

import importlib
import re
import warnings
from typing import Any

import numpy as np
import sklearn
from sklearn.base import BaseEstimator

#: The key that marks a saved estimator in a state's JSON part.
ESTIMATOR_KEY = "__lfbd_estimator__"
_ARRAY_KEY = "__lfbd_array__"
_TUPLE_KEY = "__lfbd_tuple__"
#: The keys only saved estimators, arrays and tuples use in a state's JSON part.
MARKERS = (ESTIMATOR_KEY, _ARRAY_KEY, _TUPLE_KEY)
_MAX_DEPTH = 16
_PUBLIC_MODULE = re.compile(r"sklearn(\.[a-z][a-z0-9]*)*")
_CLASS_NAME = re.compile(r"[A-Z][A-Za-z0-9]*")
_ATTRIBUTE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _public_name(cls: type) -> str | None:
    """``"sklearn.cluster.KMeans"`` for the class a public scikit-learn module
    exports (``cls.__module__`` is the private ``sklearn.cluster._kmeans``), or
    None for any other class."""
    parts = cls.__module__.split(".")
    if parts[0] != "sklearn":
        return None
    public = [p for p in parts if not p.startswith("_")]
    for end in range(len(public), 0, -1):
        module_name = ".".join(public[:end])
        if _PUBLIC_MODULE.fullmatch(module_name) is None:
            continue
        module = importlib.import_module(module_name)
        if getattr(module, cls.__name__, None) is cls:
            return f"{module_name}.{cls.__name__}"
    return None


def to_plain(value: Any, key: str, arrays: dict[str, np.ndarray]) -> Any:
    """``value`` as JSON, its numeric arrays moved into ``arrays`` under names that
    start with ``key`` (``"kmeans_.cluster_centers_"``).

    Args:
        value: Plain data, numeric arrays, public scikit-learn estimators, or lists,
            tuples and dicts of those.
        key: Where it sits in the encoder's state (``"kmeans_"``).
        arrays: Receives its arrays.

    Raises:
        TypeError: It holds something else; the message names it by its path.
    """
    return _to_plain(value, key, arrays, 0)


def _to_plain(value: Any, key: str, arrays: dict[str, np.ndarray], depth: int) -> Any:
    if depth > _MAX_DEPTH:
        raise TypeError(f"{key} nests more than {_MAX_DEPTH} levels deep.")
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, np.generic) and value.dtype.kind in "biuf":
        return value.item()
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf":
            raise TypeError(
                f"{key} is an array of dtype {value.dtype}; only numeric and bool "
                "arrays are saved."
            )
        arrays[key] = value
        return {_ARRAY_KEY: key}
    if isinstance(value, list | tuple):
        items = [
            _to_plain(v, f"{key}.{i}", arrays, depth + 1) for i, v in enumerate(value)
        ]
        return {_TUPLE_KEY: items} if isinstance(value, tuple) else items
    if isinstance(value, dict):
        for name in value:
            if not isinstance(name, str) or name in MARKERS:
                raise TypeError(f"{key} has the key {name!r}, which cannot be saved.")
        return {
            name: _to_plain(v, f"{key}.{_safe(name, key)}", arrays, depth + 1)
            for name, v in value.items()
        }
    if isinstance(value, BaseEstimator):
        name = _public_name(type(value))
        if name is None:
            raise TypeError(
                f"{key} is a {type(value).__module__}.{type(value).__name__}, an "
                "estimator that no public scikit-learn module defines, which lfbd "
                "cannot rebuild without pickle."
            )
        state = {
            attribute: _to_plain(v, f"{key}.{_safe(attribute, key)}", arrays, depth + 1)
            for attribute, v in vars(value).items()
        }
        return {
            ESTIMATOR_KEY: name,
            "sklearn_version": sklearn.__version__,
            "state": state,
        }
    raise TypeError(
        f"{key} is a {type(value).__name__}, which cannot be saved as plain data."
    )


def _safe(name: str, key: str) -> str:
    if _ATTRIBUTE.fullmatch(name) is None or name.startswith("__"):
        raise TypeError(f"{key} has the attribute name {name!r}, which is not saved.")
    return name


def from_plain(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """Rebuilds what [`to_plain()`][lfbd.encoders._estimator_state.to_plain] wrote,
    taking its arrays from ``arrays``.

    Raises:
        ValueError: ``value`` names a class that is not a public scikit-learn
            estimator or an array that is missing, or is malformed.
    """
    return _from_plain(value, arrays, 0)


def holds_markers(value: Any, depth: int = 0) -> bool:
    """Whether a JSON value holds what only
    [`to_plain()`][lfbd.encoders._estimator_state.to_plain] writes (an estimator, an
    array reference or a tuple), so that it needs `from_plain`."""
    if depth > _MAX_DEPTH:
        return True  # from_plain refuses it in one sentence
    if isinstance(value, list):
        return any(holds_markers(v, depth + 1) for v in value)
    if isinstance(value, dict):
        return any(k in MARKERS for k in value) or any(
            holds_markers(v, depth + 1) for v in value.values()
        )
    return False


def _from_plain(value: Any, arrays: dict[str, np.ndarray], depth: int) -> Any:
    if depth > _MAX_DEPTH:
        raise ValueError(f"a saved estimator nests more than {_MAX_DEPTH} levels deep.")
    if isinstance(value, list):
        return [_from_plain(v, arrays, depth + 1) for v in value]
    if not isinstance(value, dict):
        return value
    if _ARRAY_KEY in value:
        key = value[_ARRAY_KEY]
        if not isinstance(key, str) or key not in arrays:
            raise ValueError(f"the saved array {key!r} is missing.")
        return arrays[key]
    if _TUPLE_KEY in value:
        items = value[_TUPLE_KEY]
        if not isinstance(items, list):
            raise ValueError("a saved tuple is not a list.")
        return tuple(_from_plain(v, arrays, depth + 1) for v in items)
    if ESTIMATOR_KEY in value:
        cls = _trusted_class(value[ESTIMATOR_KEY])
        state = value.get("state")
        if not isinstance(state, dict):
            raise ValueError(f"the saved {value[ESTIMATOR_KEY]} has no state.")
        saved_version = value.get("sklearn_version")
        if saved_version != sklearn.__version__:
            warnings.warn(
                f"A {value[ESTIMATOR_KEY]} saved with scikit-learn {saved_version} is "
                f"read with scikit-learn {sklearn.__version__}; results may differ.",
                UserWarning,
                stacklevel=2,
            )
        estimator: BaseEstimator = object.__new__(cls)  # as unpickling: no __init__
        for attribute, item in state.items():
            if (
                not isinstance(attribute, str)
                or _ATTRIBUTE.fullmatch(attribute) is None
            ):
                raise ValueError(f"{attribute!r} is not an attribute name.")
            if attribute.startswith("__"):
                raise ValueError(f"{attribute!r} is not an attribute name.")
            estimator.__dict__[attribute] = _from_plain(item, arrays, depth + 1)
        return estimator
    return {k: _from_plain(v, arrays, depth + 1) for k, v in value.items()}


def _trusted_class(name: Any) -> type:
    """The class ``name`` (``"sklearn.cluster.KMeans"``) when a public scikit-learn
    module defines it as an estimator; nothing else is imported."""
    if not isinstance(name, str) or "." not in name:
        raise ValueError(f"{name!r} is not a scikit-learn estimator name.")
    module_name, _, class_name = name.rpartition(".")
    if (
        _PUBLIC_MODULE.fullmatch(module_name) is None
        or _CLASS_NAME.fullmatch(class_name) is None
    ):
        raise ValueError(
            f"{name!r} is not a class of a public scikit-learn module, which is all "
            "a saved encoder may name."
        )
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ValueError(f"{module_name!r} is not a scikit-learn module.") from error
    cls = getattr(module, class_name, None)
    if not (
        isinstance(cls, type)
        and issubclass(cls, BaseEstimator)
        and cls.__module__.split(".")[0] == "sklearn"
    ):
        raise ValueError(f"{name!r} is not a scikit-learn estimator.")
    return cls
