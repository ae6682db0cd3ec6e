"""Reading COLMAP sparse models: this library against pycolmap (COLMAP's own reader), binary and text.

    python benchmarks/colmap_read.py [--repetitions 5]

A simulated aerial block of about 110,000 points and 400,000 observations (400 images) is written
as a COLMAP model by ``pushbroom convert`` (binary and text), then read by
``pushbroom.exchange.colmap_binary.read_binary_model`` / ``colmap_text.read_text_model`` with the
consistency check ``check_model``, and by ``pycolmap.Reconstruction(folder)`` (extra ``benchmark``).
Medians of the repetitions and the ratio library / pycolmap are printed and written to
benchmarks/results/colmap_read.json; the binary read is also timed without compiled code
(``PUSHBROOM_NO_CODEGEN``: the record chain of points3D.bin walked in Python).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pushbroom.exchange import convert, write_conversion  # noqa: E402
from pushbroom.exchange.colmap_binary import read_binary_model  # noqa: E402
from pushbroom.exchange.colmap_model import check_model  # noqa: E402
from pushbroom.exchange.colmap_text import read_text_model  # noqa: E402
from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block  # noqa: E402


def _median_seconds(action, repetitions: int) -> float:
    times = []
    for _ in range(repetitions):
        started = time.perf_counter()
        action()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def _ours(reader, folder):
    def action():
        check_model(reader(folder))
    return action


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repetitions", type=int, default=5)
    args = parser.parse_args(argv)
    try:
        import pycolmap
    except ImportError:
        pycolmap = None
        print("pycolmap is not installed (pip install '.[benchmark]'): only this library is timed", file=sys.stderr)
    results = {}
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        simulate_frame_block(FrameBlockSpec(strips=10, images_per_strip=40, points_per_image=1000, control_points=8,
                                            check_points=0, gnss_imu=False, seed=3), work / "project")
        for kind in ("colmap-binary", "colmap-text"):
            write_conversion(convert(work / "project", work / kind, target_format=kind))
        model = read_binary_model(work / "colmap-binary")
        sizes = {"points": len(model.points), "observations": int((model.images.point3d_ids >= 0).sum()),
                 "images": len(model.images),
                 "points3D.bin_MB": round((work / "colmap-binary" / "points3D.bin").stat().st_size / 1e6, 2)}
        print(f"model: {sizes}")
        for kind, reader in (("binary", read_binary_model), ("text", read_text_model)):
            folder = work / f"colmap-{kind}"
            entry = {"library_s": _median_seconds(_ours(reader, folder), args.repetitions)}
            if pycolmap is not None:
                entry["pycolmap_s"] = _median_seconds(lambda: pycolmap.Reconstruction(str(folder)), args.repetitions)
                entry["ratio"] = entry["library_s"] / entry["pycolmap_s"]
            results[kind] = entry
        os.environ["PUSHBROOM_NO_CODEGEN"] = "1"
        results["binary_without_compiled_code"] = {
            "library_s": _median_seconds(_ours(read_binary_model, work / "colmap-binary"), args.repetitions)}
        del os.environ["PUSHBROOM_NO_CODEGEN"]
    for kind, entry in results.items():
        line = f"{kind:30s} library {entry['library_s']:.3f} s"
        if "pycolmap_s" in entry:
            line += f", pycolmap {entry['pycolmap_s']:.3f} s, ratio {entry['ratio']:.2f}"
        print(line)
    out = ROOT / "benchmarks" / "results" / "colmap_read.json"
    out.write_text(json.dumps({"model": sizes, "repetitions": args.repetitions, "results": results}, indent=2) + "\n")
    print(f"written {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
