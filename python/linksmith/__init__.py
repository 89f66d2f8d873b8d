"""LinkSmith: design planar one-degree-of-freedom linkages whose chosen joint traces a path.

The same library the ``linksmith`` command line and web app run, from Python: numpy in
and out, the GIL released while it works, Ctrl-C interrupting it.

>>> import numpy as np, linksmith
>>> t = np.linspace(0, 2 * np.pi, 100, endpoint=False)
>>> design = linksmith.synthesize(np.c_[np.cos(t), 0.6 * np.sin(t)])   # doctest: +SKIP
>>> best = design.solutions[0]                                           # doctest: +SKIP
>>> best.cd, best.od, best.joints                                        # doctest: +SKIP

Main entry points: :func:`synthesize` (a target path to mechanisms), :func:`simulate`
and :func:`simulate_with_grad` (batches of mechanisms), :func:`chamfer`,
:func:`ordered_distance`, :func:`register` (curve metrics), :class:`Mechanism`,
:class:`Atlas`, :func:`layers` and :func:`build` (making it).
"""

from __future__ import annotations

import json
import os
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np

from . import _linksmith
from ._linksmith import (
    JSON_SCHEMA,
    PRESETS,
    Atlas,
    Design,
    Mechanism,
    Solution,
    __version__,
    chamfer,
    ordered_distance,
    register,
    simulate,
    simulate_with_grad,
)

__all__ = [
    "JSON_SCHEMA",
    "PRESETS",
    "Atlas",
    "Design",
    "Mechanism",
    "Solution",
    "__version__",
    "build",
    "chamfer",
    "default_options",
    "from_pylinkage",
    "layers",
    "ordered_distance",
    "register",
    "simulate",
    "simulate_with_grad",
    "synthesize",
    "to_pylinkage",
]

ProgressArg = Union[str, bool, None, Callable[[dict], Any]]


class _Bars:
    """Draws the library's progress events as tqdm bars (one per stage)."""

    def __init__(self) -> None:
        from tqdm.auto import tqdm

        self._tqdm = tqdm
        self._bar = None

    def __call__(self, event: dict) -> None:
        kind = event["type"]
        if kind == "stage":
            self.close()
            self._bar = self._tqdm(total=event["total"], desc=event["name"], leave=False)
        elif kind == "advance" and self._bar is not None:
            self._bar.update(event["n"])
        elif kind == "value" and self._bar is not None:
            self._bar.set_postfix({event["name"]: f"{event['value']:.4g}"}, refresh=False)
        elif kind == "note":
            self._tqdm.write(event["message"])
        elif kind == "best":
            s = event["solution"]
            self._tqdm.write(
                f"best so far at {event['elapsed_s']:.1f} s: CD {s['cd']:.4g}, OD {s['od']:.4g}"
                f" ({s['joints']} joints)"
            )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _progress(progress: ProgressArg):
    """The callback the native module gets (JSON text per event), and what to close."""
    if progress is None or progress is False:
        return None, None
    if progress == "auto" or progress is True:
        try:
            handler = _Bars()
        except ImportError:
            if progress is True:
                raise
            return None, None
    elif callable(progress):
        handler = progress
    else:
        raise TypeError("progress must be 'auto', True, False, None or a callable taking a dict")

    def forward(text: str) -> None:
        handler(json.loads(text))

    return forward, getattr(handler, "close", None)


def _points(points: Any) -> list:
    array = np.asarray(points, dtype=float)
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f"points must have the shape [m, 2], got {array.shape}")
    return array.tolist()


def default_options(preset: str = "default", **options: Any) -> dict:
    """The options :func:`synthesize` runs with for ``preset`` and these overrides.

    Every field of the library's synthesis options (``retrieve``, ``rerank``,
    ``stage2_iterations``, ``od_weight``, ``max_extent``, ``min_transmission_deg``,
    ``front``, ``solutions``, ...) plus ``manufacturable`` and ``max_layers``; unknown
    names and out-of-range values raise ``ValueError`` naming the option."""
    return json.loads(_linksmith.default_options(preset, json.dumps(options)))


def synthesize(
    points: Any,
    closed: Optional[bool] = None,
    max_joints: Optional[int] = None,
    atlas: Union[Atlas, str, os.PathLike, None] = None,
    seed: int = 0,
    *,
    preset: str = "default",
    name: str = "drawing",
    units: Optional[str] = None,
    progress: ProgressArg = "auto",
    out: Union[str, os.PathLike, None] = None,
    **options: Any,
) -> Design:
    """Mechanisms whose target joint traces ``points`` (``[m, 2]``), best first.

    The same run as ``linksmith synth``: retrieval from ``atlas`` (an :class:`Atlas`, a
    directory, or ``None`` for the default atlas, built once on first use), two stages of
    batch BFGS refinement, and a dense check that every solution turns through its whole
    crank range within the buildability limits. ``closed`` is detected from the ends when
    ``None``. ``seed`` 0 starts from the retrieved mechanisms as registration placed them;
    other seeds move each start by a small random similarity. ``preset`` is ``"default"``
    (a few seconds), ``"fast"`` (about a second), ``"thorough"`` (about half a minute) or
    ``"reference"``; ``time_limit_s=S`` stops refinement after S seconds and returns the
    best verified solutions found. ``options`` are the library's option names (see
    :func:`default_options`), e.g. ``front=True``, ``solutions=5``, ``max_extent=None``.

    ``progress``: ``"auto"`` draws tqdm bars when tqdm is installed, ``False`` draws
    nothing, a callable gets each event as a dict (``{"type": "stage", "name": ...,
    "total": ...}``, ``"advance"``, ``"value"``, ``"note"``, ``"candidates"``,
    ``"verified"``, and ``"best"``: the best verified solution so far, with ``elapsed_s``,
    ``solution`` (as in ``Solution.to_json()``) and ``traced``). With ``out``, the solutions' JSON and pictures are written there once
    the run is done. Ctrl-C stops the run and raises ``KeyboardInterrupt``.
    """
    overrides = dict(options)
    overrides["seed"] = seed
    if max_joints is not None:
        overrides["max_joints"] = max_joints
    callback, close = _progress(progress)
    try:
        return _linksmith.synthesize(
            _points(points),
            closed,
            atlas=atlas,
            name=name,
            units=units,
            preset=preset,
            overrides=json.dumps(overrides),
            progress=callback,
            out=None if out is None else os.fspath(out),
        )
    finally:
        if close is not None:
            close()


def layers(mechanism: Mechanism, max_layers: Optional[int] = None, plates: bool = True) -> dict:
    """The layering of ``mechanism`` (``linksmith layers --json`` as a dict): a layer for
    every link so that links that cross during the motion never share one, replay-checked
    (``violations`` is empty when valid)."""
    return json.loads(_linksmith.layers(mechanism, max_layers, plates))


def build(
    mechanism: Mechanism,
    out_dir: Union[str, os.PathLike],
    mm_per_unit: Optional[float] = None,
    hole_mm: float = 4.0,
    bar_width_mm: float = 10.0,
    min_wall_mm: Optional[float] = None,
    max_layers: Optional[int] = None,
) -> list:
    """Writes the build files of ``mechanism`` into ``out_dir`` (as ``linksmith build``)
    and returns their paths. ``mm_per_unit`` defaults to the mechanism's units, else a
    scale that makes the median link 40 mm."""
    return _linksmith.build(
        mechanism, os.fspath(out_dir), mm_per_unit, hole_mm, bar_width_mm, min_wall_mm, max_layers
    )


def to_pylinkage(mechanism: Mechanism, angles: Optional[Sequence[float]] = None):
    """The mechanism as a ``pylinkage`` linkage (needs ``pip install pylinkage``)."""
    from ._pylinkage import to_pylinkage as convert

    return convert(mechanism, angles)


def from_pylinkage(linkage, target: Any = None, units: Optional[str] = None) -> Mechanism:
    """A ``pylinkage`` linkage of ground joints, one crank and revolute joints as a
    :class:`Mechanism`; ``target`` defaults to the last moving joint that is not the crank
    tip (pylinkage has no target joint); an index, a joint id or a joint."""
    from ._pylinkage import from_pylinkage as convert

    return convert(linkage, target=target, units=units)
