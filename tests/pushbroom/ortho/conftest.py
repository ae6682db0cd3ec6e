"""A synthetic scene for the orthorectification tests: a known texture draped on a known DEM,
imaged by a simulated pushbroom strip (the rigorous line scanner of :mod:`pushbroom.linescan`)
and by a frame camera.

The strip: one CCD line 15 mm forward of a 40 mm focal plane, 500 detectors of 40 um, 600 rows
at 20 ms; the trajectory is tabulated every 0.1 s (as GNSS/IMU samples) and interpolated by
the library's Lagrange interpolation: constant velocity 60 m/s east with a 0.25 m heave of
period 4 s, and attitude oscillations of 0.2 deg (omega, period 5 s) and 0.1 deg (kappa,
period 7 s) about a fixed attitude.  Each pixel of the rendered image is the texture at the
first DEM hit of its ray.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import rasterio
from affine import Affine
from pyproj import Transformer

from frame.camera import FrameCamera
from pushbroom.dem import DEM, localize_on_dem
from pushbroom.georef import FrameSensor
from pushbroom.georef.adapters import LineScanSensor
from pushbroom.linescan import CcdLine, LineSensor, SampledTrajectory
from pushbroom.rpc import fit_rpc

E0, N0 = 500_000.0, 5_000_000.0   # UTM 32N origin of the scene
CRS = "EPSG:32632"
DEM_RES = 2.0
DEM_SIZE = 800                    # 1600 m x 1600 m


def strip_trajectory(position0, velocity, opk0_rad, wobble=True, times=np.arange(-1.0, 13.05, 0.1)):
    """GNSS/IMU-like samples of the strip (module docstring) as a SampledTrajectory.

    ``wobble=False``: constant velocity and attitude (a smooth, satellite-like strip that a
    cubic RPC can follow).
    """
    t = np.asarray(times, float)
    pos = np.asarray(position0, float) + t[:, None] * np.asarray(velocity, float)
    opk = np.tile(np.asarray(opk0_rad, float), (len(t), 1))
    if wobble:
        pos[:, 2] += 0.25 * np.sin(2 * np.pi * t / 4.0)
        opk[:, 0] += np.radians(0.2) * np.sin(2 * np.pi * t / 5.0)
        opk[:, 2] += np.radians(0.1) * np.cos(2 * np.pi * t / 7.0)
    return SampledTrajectory.from_opk(t, pos, opk, degree=3)


def line_scanner(position0=(E0 + 300.0, N0 + 500.0, 1500.0), velocity=(60.0, 0.0, 0.0), opk0_rad=(0.01, 0.02, 0.03),
                 rows=600, crs=CRS, wobble=True):
    sensor = LineSensor("pb", focal_length_mm=40.0, pixel_size_mm=0.04, detectors=500, line_period_s=0.02,
                        lines=[CcdLine("F15", 15.0)])
    return LineScanSensor(sensor, "F15", 0.0, strip_trajectory(position0, velocity, opk0_rad, wobble), rows, crs=crs)


def terrain(x, y):
    u, v = x - E0, y - N0
    return (300.0 + 60.0 * np.sin(u / 180.0) * np.cos(v / 230.0)
            + 40.0 * np.exp(-((u - 800.0) ** 2 + (v - 800.0) ** 2) / (2 * 200.0 ** 2)))


FEATURES = np.array([(u, v) for u in np.arange(700.0, 1500.0, 60.0) for v in np.arange(250.0, 1400.0, 60.0)])


def texture(x, y):
    """Ground texture: smooth analytic pattern plus Gaussian spots (sigma 4 m) every 60 m."""
    u, v = np.asarray(x) - E0, np.asarray(y) - N0
    base = 100.0 + 40.0 * np.sin(2 * np.pi * u / 47.0) * np.cos(2 * np.pi * v / 61.0) + 30.0 * np.sin(2 * np.pi * (u + v) / 83.0)
    # spots on a regular lattice: the nearest lattice node only (cheap, exact to 1e-30)
    fu = np.clip(np.round((u - 700.0) / 60.0), 0, 13) * 60.0 + 700.0
    fv = np.clip(np.round((v - 250.0) / 60.0), 0, 19) * 60.0 + 250.0
    return base + 60.0 * np.exp(-((u - fu) ** 2 + (v - fv) ** 2) / (2 * 4.0 ** 2))


def write_dem(path):
    xc = E0 + DEM_RES * (np.arange(DEM_SIZE) + 0.5)
    yc = N0 + DEM_SIZE * DEM_RES - DEM_RES * (np.arange(DEM_SIZE) + 0.5)
    z = terrain(xc[None, :], yc[:, None])
    with rasterio.open(path, "w", driver="GTiff", width=DEM_SIZE, height=DEM_SIZE, count=1, dtype="float64",
                       crs=CRS, transform=Affine(DEM_RES, 0, E0, 0, -DEM_RES, N0 + DEM_SIZE * DEM_RES)) as ds:
        ds.write(z, 1)
    return DEM.from_file(path)


def frame_sensor(position=(E0 + 800.0, N0 + 800.0, 1500.0)):
    cam = FrameCamera(focal_length_mm=50.0, pixel_size_mm=0.05, width=600, height=500)
    return FrameSensor.from_opk(cam, list(position), [0.03, -0.02, 0.4], crs=CRS)


def render(sensor, dem):
    """Source image: the texture at the first DEM hit of each pixel's ray (float32)."""
    cc, rr = np.meshgrid(np.arange(sensor.width, dtype=float), np.arange(sensor.height, dtype=float))
    x, y, _, ok = localize_on_dem(sensor, cc, rr, dem)
    assert ok.all()
    return texture(x, y).astype(np.float32)


def write_image(path, array):
    with rasterio.open(path, "w", driver="GTiff", width=array.shape[1], height=array.shape[0], count=1,
                       dtype=array.dtype.name, tiled=True, blockxsize=128, blockysize=128) as ds:
        ds.write(array, 1)
    return path


def placement(ortho, transform, truth_fn, blocks=3, iterations=5, stride=2):
    """Shift (dx, dy) in output pixels of the orthoimage against the truth texture, per block.

    Gauss-Newton on  ortho(p) = g * truth(p + d) + o  over the valid pixels of each block (gain g
    and offset o absorb the blur of resampling), truth evaluated analytically.  Returns an
    array (n_blocks, 2) of shifts in pixels (x to the east, y to the north).
    """
    rows, cols = ortho.shape
    cc, rr = np.meshgrid(np.arange(cols) + 0.5, np.arange(rows) + 0.5)
    X, Y = transform @ (cc, rr)
    res = abs(transform.a)
    shifts = []
    for bi in range(blocks):
        for bj in range(blocks):
            sl = (slice(bi * rows // blocks, (bi + 1) * rows // blocks), slice(bj * cols // blocks, (bj + 1) * cols // blocks))
            o, x, y = (a[sl][::stride, ::stride].ravel() for a in (ortho, X, Y))
            ok = np.isfinite(o)
            if ok.sum() < 200:
                continue
            o, x, y = o[ok].astype(float), x[ok], y[ok]
            p = np.array([0.0, 0.0, 1.0, 0.0])  # dx, dy (m), gain, offset
            for _ in range(iterations):
                t = truth_fn(x + p[0], y + p[1])
                e = 1e-3
                tx = (truth_fn(x + p[0] + e, y + p[1]) - truth_fn(x + p[0] - e, y + p[1])) / (2 * e)
                ty = (truth_fn(x + p[0], y + p[1] + e) - truth_fn(x + p[0], y + p[1] - e)) / (2 * e)
                a = np.column_stack([p[2] * tx, p[2] * ty, t, np.ones_like(t)])
                r = o - (p[2] * t + p[3])
                p += np.linalg.lstsq(a, r, rcond=None)[0]
            shifts.append(p[:2] / res)
    return np.array(shifts)


@pytest.fixture(scope="session")
def scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ortho_scene")
    dem = write_dem(folder / "dem.tif")
    pb = line_scanner()
    fr = frame_sensor()
    return SimpleNamespace(
        folder=folder, dem=dem, dem_path=folder / "dem.tif", crs=CRS, texture=texture,
        pushbroom=pb, pushbroom_image=write_image(folder / "pushbroom.tif", render(pb, dem)),
        frame=fr, frame_image=write_image(folder / "frame.tif", render(fr, dem)),
        placement=placement, line_scanner=line_scanner, frame_sensor=frame_sensor, E0=E0, N0=N0,
    )


def fit_rpc_to(sensor, h_range=(200.0, 450.0)):
    """RPC00B fitted to a sensor in UTM 32N, seen in longitude and latitude (pyproj)."""
    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True)
    to_geo = Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True)

    def project(lon, lat, h):
        col, row, ok = sensor.project(*to_utm.transform(lon, lat), h)
        return np.where(ok, col, np.nan), np.where(ok, row, np.nan)

    cc, rr = np.meshgrid(np.linspace(0, sensor.width - 1, 9), np.linspace(0, sensor.height - 1, 9))
    corners = [sensor.localize(cc, rr, h)[:2] for h in h_range]
    lon, lat = to_geo.transform(np.concatenate([c[0].ravel() for c in corners]),
                                np.concatenate([c[1].ravel() for c in corners]))
    return fit_rpc(project, (lon.min(), lon.max(), lat.min(), lat.max(), *h_range),
                   width=sensor.width, height=sensor.height)


@pytest.fixture(scope="session")
def smooth_strip(scene):
    """A strip with constant velocity and attitude (satellite-like), its image and an RPC fitted to it."""
    strip = scene.line_scanner(wobble=False)
    image = write_image(scene.folder / "smooth_strip.tif", render(strip, scene.dem))
    rpc, report = fit_rpc_to(strip)
    return strip, image, rpc, report


def frame_control(sensor, n=12, heights=(150.0, 300.0, 450.0, 600.0)):
    """Ground points over the frame image at several heights with their exact projections."""
    cc, rr = np.meshgrid(np.linspace(0, sensor.width - 1, n), np.linspace(0, sensor.height - 1, n))
    ground, image = [], []
    for h in heights:
        x, y, _ = sensor.localize(cc.ravel(), rr.ravel(), h)
        ground.append(np.column_stack([x, y, np.full(x.size, h)]))
        image.append(np.column_stack([cc.ravel(), rr.ravel()]))
    return np.vstack(ground), np.vstack(image)
