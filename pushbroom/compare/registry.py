"""The models that ``pushbroom compare`` knows, and what each needs to be available.

A model is a :class:`ModelEntry`.  Two scopes exist:

- ``"block"``: the model is evaluated by its ``evaluate(context, control, check)`` over the whole
  block with the chosen control: ``rigorous`` (the frame bundle adjustment
  :func:`frame.bundle.adjust_block` on frame projects, the line-scanner block adjustment
  :func:`pushbroom.linescan.bundle.adjust_linescan_block` on pushbroom projects) and ``rpc``
  (an RPC fitted to every image's a priori rigorous model, refined with the control,
  :mod:`pushbroom.compare.rpc_engine`);
- ``"image"``: one empirical model per image, fitted to that image's control observations
  (``dlt``, ``affine``, ``poly2d``), evaluated per image and intersected over the images.

Further models plug in with :func:`register_model`; an entry's ``missing(kind)`` returns why it
cannot run on a project of that kind (``"frame"`` or ``"pushbroom"``), or None, and the command
refuses such a model with that reason instead of failing half-way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from frame.errors import InputError

from ..empirical import AffineModel, DLTModel, Poly2DModel

__all__ = ["ModelEntry", "register_model", "registered_models", "resolve_models"]


@dataclass
class ModelEntry:
    """One comparable model.

    Attributes
    ----------
    name : str
    description : str
    scope : {"block", "image"}
    missing : callable
        ``missing(project_kind) -> str | None``: why the model cannot run on such a project.
    fit_image : callable or None
        Image scope: ``fit_image(ground_xyz (n, 3), col_row (n, 2), sigma_px) -> fitted model``
        with ``project``/``localize``.
    ground_to_image : bool
        Image scope: True for models whose ground is intersected over images in 3D (DLT,
        affine), False for image -> ground 2D models (poly2d: planimetry only).
    evaluate : callable or None
        Block scope: ``evaluate(context, control, check) -> (ground, pixels, counts, note,
        check_vectors)`` with a :class:`pushbroom.compare.frame_engine.ComparisonContext` and the
        ground point indices of the control and check points.
    """

    name: str
    description: str
    scope: str
    missing: Callable
    fit_image: Callable | None = None
    ground_to_image: bool = True
    evaluate: Callable | None = None


_REGISTRY: dict = {}


def register_model(entry: ModelEntry, replace: bool = False) -> None:
    """Add a model under ``entry.name`` (``replace=True`` to override an existing one)."""
    if entry.scope not in ("block", "image"):
        raise InputError(f"register_model: scope must be 'block' or 'image', found {entry.scope!r}")
    if entry.scope == "block" and entry.evaluate is None:
        raise InputError(f"register_model: block-scope model {entry.name!r} needs an evaluate function")
    if entry.scope == "image" and entry.fit_image is None:
        raise InputError(f"register_model: image-scope model {entry.name!r} needs a fit_image function")
    if entry.name in _REGISTRY and not replace:
        raise InputError(f"register_model: a model named {entry.name!r} is already registered")
    _REGISTRY[entry.name] = entry


def registered_models() -> list:
    return list(_REGISTRY)


def resolve_models(names, project_kind: str) -> list:
    """Entries for ``names``, refusing unknown or unavailable models with the reason.

    Raises
    ------
    InputError
        ``--models``: unknown name (listing the known ones), or a model that is not available
        for this project (naming what is missing).
    """
    entries, problems = [], []
    for name in names:
        entry = _REGISTRY.get(name)
        if entry is None:
            problems.append(f"unknown model {name!r} (known: {', '.join(sorted(_REGISTRY))})")
            continue
        reason = entry.missing(project_kind)
        if reason:
            problems.append(f"model {name!r} is not available: {reason}")
            continue
        entries.append(entry)
    if problems:
        raise InputError("--models: " + "; ".join(problems))
    if not entries:
        raise InputError("--models: expected at least one model name, found none")
    return entries


def _available(kind):
    return None


def _rigorous(context, control, check):
    if context.kind == "pushbroom":
        from .linescan_engine import evaluate_linescan_rigorous

        return evaluate_linescan_rigorous(context.fit_block, context.obs, control, check, context.reference)
    from .frame_engine import evaluate_frame_rigorous

    return evaluate_frame_rigorous(context.fit_block, context.obs, control, check, context.reference)


def _rpc(context, control, check):
    from ..rpc.fit import height_range
    from .apriori import apriori_images, fit_image_rpc
    from .geodetic import GeodeticMapping
    from .rpc_engine import evaluate_rpc

    if "rpc" not in context.cache:  # the a priori models do not depend on the control: fit once
        mapping = GeodeticMapping.for_block(context.block, context.local_origin)
        heights = height_range(mapping.to_geodetic(context.reference)[2])  # ellipsoidal
        fits = [fit_image_rpc(image, mapping, heights) for image in apriori_images(context.block)]
        context.cache["rpc"] = (mapping, fits)
        fits = [f.judged(context.rpc_max_fit_error_px) for f in fits]
        context.cache["rpc"] = (mapping, fits)
        reports = [f.report for f in fits if f.report is not None]
        if reports:
            worst = max(reports, key=lambda r: r.max_error_px)
            rms = float(np.sqrt(np.mean([r.rms_error_px**2 for r in reports])))
            unusable = sum(f.unusable for f in fits)
            context.notes.append(
                f"rpc: RPCs fitted to the a priori rigorous models of {len(reports)} of {len(fits)} images "
                f"(ground: {mapping.description}); independent check grid RMS {rms:.3g} px, max {worst.max_error_px:.3g} px"
                + (f"; {unusable} of them unusable (max error above {context.rpc_max_fit_error_px:g} px, "
                   "--rpc-max-fit-error-px): left out of the rpc model" if unusable else ""))
    mapping, fits = context.cache["rpc"]
    return evaluate_rpc(fits, context.fit_block, context.obs, control, check, context.reference, mapping,
                        context.rpc_refinement)


def _poly2d(degree):
    return lambda ground, image, sigma_px: Poly2DModel.fit(image, ground[:, :2], degree=degree, sigma_m=1.0)


register_model(ModelEntry("rigorous", "rigorous block adjustment: frame bundle (collinearity, GNSS/IMU, tie points) "
                          "or line-scanner strips (trajectory model, GNSS/IMU, tie points)", "block", _available,
                          evaluate=_rigorous))
register_model(ModelEntry("dlt", "direct linear transformation (11 coefficients per image)", "image",
                          _available, lambda g, i, s: DLTModel.fit(g, i, s)))
register_model(ModelEntry("affine", "affine transformation with elevation (8 coefficients per image)", "image",
                          _available, lambda g, i, s: AffineModel.fit(g, i, s)))
register_model(ModelEntry("poly2d", "2D polynomial image -> ground, degree 3 (20 coefficients per image)", "image",
                          _available, _poly2d(3), ground_to_image=False))
register_model(ModelEntry("poly2d1", "2D polynomial image -> ground, degree 1 (6 coefficients per image)", "image",
                          _available, _poly2d(1), ground_to_image=False))
register_model(ModelEntry("poly2d2", "2D polynomial image -> ground, degree 2 (12 coefficients per image)", "image",
                          _available, _poly2d(2), ground_to_image=False))
register_model(ModelEntry("rpc", "RPC fitted to each image's a priori rigorous model, refined with the control "
                          "(image-space correction)", "block", _available, evaluate=_rpc))
