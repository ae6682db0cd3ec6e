"""The adjustment of any block a project folder describes: frame, pushbroom and satellite images.

:func:`adjust_project_block` picks the model by the block (a :class:`pushbroom.linescan.block.LinescanBlock`
with strips, else a :class:`frame.block.FrameBlock`) and adds the satellite images of
``block.satellite`` as their component (:mod:`pushbroom.satellite.adjustment`); the command line
and the API use it alike.
"""

from __future__ import annotations

from frame.bundle import BundleOptions, adjust_block, build_bundle

from .linescan.block import LinescanBlock
from .satellite.adjustment import satellite_components

__all__ = ["adjust_project_block"]


def adjust_project_block(block, options: BundleOptions | None = None):
    """Adjust ``block`` with every kind of image it holds; returns a BundleResult or a LinescanResult."""
    options = options or BundleOptions.from_settings(block.settings)
    if isinstance(block, LinescanBlock):
        from .linescan.bundle import adjust_linescan_block

        return adjust_linescan_block(block, options)
    return adjust_block(block, options, build_bundle(block, satellite_components(block)))
