"""A small project folder of satellite images (docs/project-format.md, "Satellite and RPC images").

Two RPC images of one rpc sensor (a JSON RPC stating its image size, an RPB without it) over
longitude 20, latitude 10 in EPSG:4979, and, when a DIMAP writer is given, a third image with the
rigorous metadata of a satellite sensor.
"""

from __future__ import annotations

import json

from helpers.synthetic_rpc import plane_rpc

RPC_SENSOR = """format = 1
crs = "EPSG:4979"

[[sensors]]
id = "pleiades"
type = "rpc"
correction = "affine"
"""

SATELLITE_SENSOR = """
[[sensors]]
id = "spot"
type = "satellite"
refraction = false
"""

GROUND = """point,x,y,z,sigma_x,sigma_y,sigma_z,role
g1,20.01,10.02,120.0,0.5,0.5,1.0,control
g2,20.03,10.01,150.0,0.5,0.5,1.0,check
"""

RPC_POINTS = """point,image,col,row
g1,a,100.5,200.0
g1,b,5000.0,3.0
"""
DIMAP_POINTS = """g1,c,10.0,20.0
t1,a,999.5,799.5
t1,c,1999.5,2999.5
"""


def satellite_rpc():
    """The RPC of image ``a``: sample linear in longitude, line in latitude, centre (500, 400)."""
    return plane_rpc(lat_off=10.0, lon_off=20.0, line_off=400.0, line_scale=400.0, lat_scale=0.05, lon_scale=0.05)


def write_satellite_project(folder, write_dimap=None):
    """Write the project into ``folder``; ``write_dimap(path)`` adds the DIMAP image ``c`` (3000 x 2000 px)."""
    models = folder / "models"
    models.mkdir(parents=True)
    rpc = satellite_rpc()
    (models / "a.json").write_text(json.dumps({"RPC": rpc.to_gdal(), "width": 1000, "height": 800}))
    rpc.replace(samp_off=4000.0).to_rpb(models / "b.RPB")
    rows = "image,sensor,model\na,pleiades,models/a.json\nb,pleiades,models/b.RPB\n"
    points = RPC_POINTS
    toml = RPC_SENSOR
    if write_dimap is not None:
        write_dimap(models / "c.xml")
        rows += "c,spot,models/c.xml\n"
        points += DIMAP_POINTS
        toml += SATELLITE_SENSOR
    (folder / "project.toml").write_text(toml)
    (folder / "satellite_images.csv").write_text(rows)
    (folder / "ground_points.csv").write_text(GROUND)
    (folder / "image_points.csv").write_text(points)
    return folder
