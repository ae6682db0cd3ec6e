"""The project folder: reading and validating it (docs/project-format.md), and writing results atomically.

``read_project(folder)`` turns a project folder into a validated :class:`frame.block.FrameBlock`
(or a :class:`pushbroom.linescan.block.LinescanBlock` with line scanners; satellite images are the
``satellite`` part of either); every problem in any file raises
:class:`frame.errors.ProjectFormatError` naming the file, line and column or key.  Every key and
column, with its type, range, default and choices, is declared once in :mod:`.schema`.
``write_files_atomically(out_dir, files)`` writes result files all or nothing.
The folder format is documented in ``docs/project-format.md``.
"""

from frame.errors import ProjectFormatError

from .atomic import write_files_atomically
from .csv_table import CsvTable, read_csv
from .reader import FORMAT_VERSION, read_project

__all__ = [
    "FORMAT_VERSION",
    "CsvTable",
    "ProjectFormatError",
    "read_csv",
    "read_project",
    "write_files_atomically",
]
