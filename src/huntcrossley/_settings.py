"""The settings objects the scenarios and the teleoperator share: validated when built, copied with
changes, read from a mapping (a TOML table)."""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np

from huntcrossley._validate import MAX_INT, InputError, nonnegative, positive
from huntcrossley.model.contact import HuntCrossley

__all__ = ["MAX_SAMPLES", "Settings"]

#: the most samples (duration / dt) one simulated run may have: 1000 s at 1 kHz. The section III
#: study keeps every estimator's history, about 0.8 kB per sample, so this bounds a run to about
#: 1 GB of memory and a few minutes.
MAX_SAMPLES = 1_000_000

_NUMBER_FIELDS = {}


def _number_fields(cls):
    """``(name, optional, whole)`` of each number field of a settings class, by its annotation
    (``float``, ``int``, optional or not), read once per class: a sweep builds a setup per point."""
    out = _NUMBER_FIELDS.get(cls)
    if out is None:
        out = []
        for f in fields(cls):
            kinds = {part.strip() for part in str(f.type).split("|")}
            if not kinds or not kinds <= {"float", "int", "None"} or kinds == {"None"}:
                continue
            out.append((f.name, "None" in kinds, kinds <= {"int", "None"}))
        out = _NUMBER_FIELDS[cls] = tuple(out)
    return out


class Settings:
    """Shared by the scenario settings: a copy with some values changed, validated again."""

    def with_(self, **changes):
        """A copy with some settings changed (an unknown name raises :class:`InputError`)."""
        names = {f.name for f in fields(self) if f.init}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise InputError(f"unknown setting {unknown[0]!r} of {type(self).__name__}; settings are "
                             f"{', '.join(sorted(names))}")
        return replace(self, **changes)

    def with_mapping(self, values, where="settings"):
        """A copy with the settings named in ``values`` (a mapping, as a TOML file gives it)
        changed; arrays become tuples. An unknown name raises :class:`InputError`; the values are
        checked as :meth:`with_` checks them."""
        names = [f.name for f in fields(self)]
        changes = {}
        for key, value in values.items():
            if key not in names:
                raise InputError(f"{where}: unknown setting {key!r}; settings are {', '.join(names)}")
            changes[key] = tuple(value) if isinstance(value, list) else value
        return self.with_(**changes)

    def _check_types(self):
        """Refuse a value of the wrong kind by its field's annotation: a number field (``float``,
        ``int``, optional or not) takes a real number, not a string or a bool (a TOML file's
        ``rtt = "2"`` or ``rtt = true``)."""
        for name, optional, whole in _number_fields(type(self)):
            value = getattr(self, name)
            if value is None and optional:
                continue
            if whole and isinstance(value, bool | np.bool_):
                raise InputError(f"{name} must be a non-negative whole number, got {value!r}")
            if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer
                                                                    | np.floating):
                raise InputError(f"{name} must be a number, got {value!r} "
                                 f"({type(value).__name__})")
            if isinstance(value, int | np.integer) and abs(int(value)) > MAX_INT:
                raise InputError(f"{name} must be at most 2^63 - 1 in magnitude, got {value:.3g}")
            if not math.isfinite(value):
                raise InputError(f"{name} must be finite, got {value!r}")

    @staticmethod
    def _check_force(name, K, B, n, depth, rate, where):
        """Refuse a material whose force at ``depth`` and ``rate`` (``where`` says what they are)
        exceeds :data:`~huntcrossley.model.vector.FORCE_MAX`, beyond which every estimator
        rejects a sample as implausible: its run would only overflow."""
        from huntcrossley.model.vector import FORCE_MAX

        try:
            force = (K + B * abs(rate)) * max(depth, 0.0) ** n  # no force out of contact
        except OverflowError:  # Python floats raise where NumPy's would be inf
            force = math.inf
        if not force <= FORCE_MAX:
            raise InputError(f"{name} K={K:g}, B={B:g}, n={n:g} gives {force:.3g} N at {where}, above "
                             f"the {FORCE_MAX:g} N beyond which the estimators reject a sample as "
                             "implausible")

    def _check(self, positives, nonnegatives=()):
        """The checks every scenario makes: the kinds of values, the material, signs, and 10 to
        :data:`MAX_SAMPLES` samples."""
        self._check_types()
        HuntCrossley(self.K, self.B, self.n)
        if hasattr(self, "terms"):
            from huntcrossley.model.chebyshev import MAX_TERMS

            if not (1 <= self.terms <= MAX_TERMS and float(self.terms).is_integer()):
                raise InputError(f"terms must be a whole number from 1 to {MAX_TERMS}, got {self.terms!r}")
        for name in positives:
            positive(name, getattr(self, name))
        for name in nonnegatives:
            nonnegative(name, getattr(self, name))
        if self.duration < 10 * self.dt:
            raise InputError(f"duration must be at least 10 samples, got {self.duration:.12g} s")
        if self.duration / self.dt > MAX_SAMPLES:
            raise InputError(f"duration must be at most {MAX_SAMPLES:,} samples "
                             f"({MAX_SAMPLES * self.dt:g} s at {1 / self.dt:g} Hz), got "
                             f"{self.duration:.12g} s")

