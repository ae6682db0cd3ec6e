"""The exchange formats users bring, read into a frame project and written from one (docs/exchange-formats.md).

One module per format, and one for the conversions ``pushbroom convert`` runs:

- :mod:`.colmap_model`, :mod:`.colmap_text`, :mod:`.colmap_binary`: COLMAP sparse models
  (``cameras``, ``images``, ``points3D`` as ``.txt`` or ``.bin``) in memory, read and written;
- :mod:`.colmap_project`: their conventions mapped exactly onto a frame block and back (poses,
  pixel origin, camera models onto the frame camera and the set ``radial_tangential``);
- :mod:`.opk_text`: omega-phi-kappa text exports (image, X, Y, Z, omega, phi, kappa in a stated
  layout);
- :mod:`.patb`: the PAT-B image coordinate (``.im``), control point (``.con``) and orientation
  (``.ori``) files;
- :mod:`.project_source`: a project to export, as given or as adjusted (``out/``);
- :mod:`.conversions`: every conversion, project on one side, checked before anything is written.
"""

from .conversions import FORMATS, Conversion, ConvertOptions, convert, detect_source, detect_target, write_conversion

__all__ = ["FORMATS", "Conversion", "ConvertOptions", "convert", "detect_source", "detect_target", "write_conversion"]
