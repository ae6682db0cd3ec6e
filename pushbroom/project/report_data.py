"""What the figures of report.html draw, gathered from a block result of any kind (:mod:`.html_report`).

The image observations of frame, line and satellite images in one set of arrays (integer image
codes, never a sort of a million string ids), the projection centres and trajectories in plan, and
the tiles of the block mosaic (frame images at their projection centres, shrunk so that
neighbours do not overlap).
"""

from __future__ import annotations

import numpy as np

from . import report_figures as figures

__all__ = ["image_observations", "point_rows", "projection_centres", "tile_half_size", "frame_tiles"]


def point_rows(result, point_ids) -> np.ndarray:
    """Rows of ``result.points_xyz`` of the points ``point_ids`` (-1 for a point not in the adjustment)."""
    ids = np.asarray(result.bundle.point_ids, dtype=str)
    order = np.argsort(ids)
    wanted = np.asarray(point_ids, dtype=str)
    at = np.clip(np.searchsorted(ids[order], wanted), 0, max(len(ids) - 1, 0))
    rows = order[at] if len(ids) else np.zeros(len(wanted), dtype=np.int64)
    return np.where(ids[rows] == wanted, rows, -1) if len(ids) else rows - 1


def image_observations(result) -> dict:
    """Every image observation of a block result, of frame, line and satellite images alike.

    Returns dict: per observation ``code`` (its image, an index into ``names``), ``point_row``
    (its point's row of ``result.points_xyz``, -1 for none), ``col``, ``row`` (px, measured),
    ``v`` (n, 2) px (v_col, v_row = adjusted - measured), ``active`` (bool); per image ``names``
    (ids), ``size`` (k, 2) px (nan where unknown: line and satellite images) and ``eo_row`` (its
    row of ``result.eo_position`` for frame images, -1 for the others).
    """
    b = result.bundle
    block = b.block
    linescan = hasattr(block, "strips")
    frame_block = block.frame if linescan else block
    residual_groups = [g.name for g in b.problem.residual_groups]
    parts = []  # (code, point_row, col_row, v, active) with codes local to the part's names
    names, size, eo_row = [], [], []

    def add_images(ids, widths_heights, eo):
        names.append(np.asarray(ids, dtype=str))
        size.append(np.asarray(widths_heights, dtype=float).reshape(-1, 2))
        eo_row.append(np.asarray(eo, dtype=np.int64))

    offset = 0
    if linescan:
        add_images(block.images.ids, np.full((len(block.images.ids), 2), np.nan), np.full(len(block.images.ids), -1))
        parts.append((b.line_obs["image"], b.line_obs["point"], block.observations.col_row[b.line_obs["kept"]],
                      result.residuals_px, result.observation_active))
        offset = len(block.images.ids)
    frame_images = frame_block is not None and len(frame_block.images) and "image_points" in residual_groups
    if frame_images:
        cameras = frame_block.cameras
        wh = [(cameras[c].width, cameras[c].height) for c in frame_block.images.camera_ids]
        add_images(frame_block.images.ids, wh, np.arange(len(frame_block.images.ids)))
        if linescan:
            group = b.problem.group("image_points")
            parts.append((offset + np.asarray(b.frame_obs["image"]), b.frame_obs["point"],
                          frame_block.observations.col_row[b.frame_obs["kept"]], result.frame_residuals_px,
                          group.active))
        else:
            parts.append((b.observation_image, b.observation_point, block.observations.col_row[b.kept_observations],
                          result.residuals_px, result.observation_active))
        offset += len(frame_block.images.ids)
    satellite = getattr(result, "components", {}).get("satellite")
    if satellite is not None:
        ids, code = np.unique(np.asarray(satellite.image_ids, dtype=str), return_inverse=True)
        add_images(ids, np.full((len(ids), 2), np.nan), np.full(len(ids), -1))
        parts.append((offset + code, point_rows(result, satellite.point_ids),
                      block.satellite.observations.col_row[satellite.observation_index], satellite.residuals_px,
                      satellite.active))
    col_row = np.vstack([np.asarray(p[2], dtype=float).reshape(-1, 2) for p in parts]) if parts else np.zeros((0, 2))
    return {"code": np.concatenate([np.asarray(p[0], dtype=np.int64) for p in parts]) if parts else np.zeros(0, int),
            "point_row": np.concatenate([np.asarray(p[1], dtype=np.int64) for p in parts]) if parts else np.zeros(0, int),
            "col": col_row[:, 0], "row": col_row[:, 1],
            "v": np.vstack([np.asarray(p[3], dtype=float).reshape(-1, 2) for p in parts]) if parts else np.zeros((0, 2)),
            "active": np.concatenate([np.asarray(p[4], dtype=bool) for p in parts]) if parts else np.zeros(0, bool),
            "names": np.concatenate(names) if names else np.zeros(0, str),
            "size": np.vstack(size) if size else np.zeros((0, 2)),
            "eo_row": np.concatenate(eo_row) if eo_row else np.zeros(0, np.int64)}


def projection_centres(result):
    """Perspective centres in plan (frame images) and the strips' trajectories, or None."""
    parts = []
    if getattr(result, "eo_position", None) is not None and len(result.eo_position):
        parts.append(result.eo_position[:, :2])
    for traj in getattr(result, "trajectories", None) or []:
        pick = figures.subsample(len(traj["position"]), 200)
        parts.append(traj["position"][pick, :2])
    return np.vstack(parts) if parts else None


def tile_half_size(centre: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Half width and height (m) of the mosaic's tiles: 0.45 of the typical spacing of the projection
    centres along X and along Y (their nearest neighbours in that direction), so neighbours do not overlap."""
    aspect = float(np.median(size[:, 0] / size[:, 1])) if len(size) else 1.0
    if len(centre) < 2:
        return np.array([0.5 * aspect, 0.5]) * 100.0
    from scipy.spatial import cKDTree

    k = min(len(centre), 9)
    _, near = cKDTree(centre).query(centre, k=k)
    d = centre[near[:, 1:]] - centre[:, None, :]
    spacing = []
    for axis in (0, 1):
        along = np.abs(d[..., axis]) > 2 * np.abs(d[..., 1 - axis])
        gap = np.where(along, np.abs(d[..., axis]), np.inf).min(axis=1)
        gap = gap[np.isfinite(gap)]
        spacing.append(float(np.median(gap)) if len(gap) else np.nan)
    if not np.isfinite(spacing[0]) and not np.isfinite(spacing[1]):
        spacing = [float(np.median(np.hypot(d[:, 0, 0], d[:, 0, 1])))] * 2
    elif not np.isfinite(spacing[0]):
        spacing[0] = spacing[1] * aspect
    elif not np.isfinite(spacing[1]):
        spacing[1] = spacing[0] / aspect
    return 0.45 * np.array(spacing)


def frame_tiles(result, obs, rows):
    """The tiles of :func:`.report_figures.residual_mosaic_png` for the observations ``rows``
    (None unless they are all of frame images)."""
    codes = obs["code"][rows]
    if len(codes) == 0 or np.any(obs["eo_row"][codes] < 0):
        return None
    frame = np.flatnonzero(obs["eo_row"] >= 0)
    centre = np.asarray(result.eo_position[obs["eo_row"][frame], :2], dtype=float)
    size = obs["size"][frame]
    tile_of = np.full(len(obs["names"]), -1, dtype=np.int64)
    tile_of[frame] = np.arange(len(frame))
    half = np.tile(tile_half_size(centre, size), (len(centre), 1))
    return {"centre": centre, "half": half, "size": size, "image": tile_of[codes],
            "col_row": np.stack([obs["col"][rows], obs["row"][rows]], axis=1)}
