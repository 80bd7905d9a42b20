"""Geodetic exports against an independent conversion (PROJ through pyproj): the scenario's
local frame as PROJ's topocentric (east-north-up) frame at the origin, converted to WGS84; and
the exported QGroundControl plans against api/qgc-plan.schema.json."""

from __future__ import annotations

import json
import subprocess

import jsonschema
import numpy as np
import pyproj
import pytest

import skycover
from conftest import ROOT

ORIGIN = {"lat": -33.8568, "lon": 151.2153, "alt": 25.0, "flight_altitude": 80.0}


def proj_enu_to_wgs84(origin):
    """ENU (m) at the origin -> (lon, lat in degrees, ellipsoidal height m), by PROJ alone."""
    return pyproj.Transformer.from_pipeline(
        "+proj=pipeline "
        f"+step +inv +proj=topocentric +ellps=WGS84 +lat_0={origin['lat']} +lon_0={origin['lon']} +h_0={origin['alt']} "
        "+step +inv +proj=cart +ellps=WGS84 "
        "+step +proj=unitconvert +xy_in=rad +xy_out=deg"
    )


def scenario():
    d = json.loads(skycover.load_scenario("urban-nofly-n20").to_json())
    d["name"] = "sydney"
    d["episode_length"] = 40
    d["geodetic"] = ORIGIN
    return d


def test_to_wgs84_matches_proj():
    s = skycover.load_scenario(scenario())
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 1000, (200, 2))
    ours = s.to_wgs84(pts)
    lon, lat, h = proj_enu_to_wgs84(ORIGIN).transform(pts[:, 0], pts[:, 1], np.full(200, 80.0))
    # 1e-9 degrees is about 0.1 mm.
    np.testing.assert_allclose(ours[:, 0], lat, atol=1e-9)
    np.testing.assert_allclose(ours[:, 1], lon, atol=1e-9)
    np.testing.assert_allclose(ours[:, 2], h, atol=1e-4)


def test_run_exports_match_proj_and_the_plan_schema(skycover_bin, tmp_path):
    (tmp_path / "sydney.json").write_text(json.dumps(scenario()))
    out = tmp_path / "out"
    subprocess.run(
        [str(skycover_bin), "run", "sydney.json", "--planners", "convex", "--episodes", "1", "--seed", "2",
         "--export-geo", "--waypoint-period", "7", "--out", str(out)],
        check=True, capture_output=True, cwd=tmp_path,
    )
    results = json.loads((out / "results.json").read_text())
    traj = np.array(results[0]["trajectory"])  # (41, 20, 2), episode 0
    t = proj_enu_to_wgs84(ORIGIN)
    gj = json.loads((out / "geo/sydney/convex/episode-0.geojson").read_text())
    tracks = [f for f in gj["features"] if f["properties"]["kind"] == "trajectory"]
    assert len(tracks) == 20
    for f in tracks:
        i = f["properties"]["index"]
        c = np.array(f["geometry"]["coordinates"])
        lon, lat, h = t.transform(traj[:, i, 0], traj[:, i, 1], np.full(len(traj), 80.0))
        np.testing.assert_allclose(c[:, 0], lon, atol=1e-9)
        np.testing.assert_allclose(c[:, 1], lat, atol=1e-9)
        np.testing.assert_allclose(c[:, 2], h, atol=1e-4)

    schema = json.loads((ROOT / "api" / "qgc-plan.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    zones = scenario()["no_fly_zones"]
    for i in range(20):
        plan = json.loads((out / f"geo/sydney/convex/episode-0/u{i}.plan").read_text())
        validator.validate(plan)
        items = plan["mission"]["items"]
        # Takeoff at the start, then periods 7, 14, 21, 28, 35 and 40.
        periods = [0, 7, 14, 21, 28, 35, 40]
        assert [it["command"] for it in items] == [22] + [16] * 6
        lon, lat, _ = t.transform(traj[periods, i, 0], traj[periods, i, 1], np.full(7, 80.0))
        np.testing.assert_allclose([it["params"][4] for it in items], lat, atol=1e-9)
        np.testing.assert_allclose([it["params"][5] for it in items], lon, atol=1e-9)
        # The convex planner keeps every UAV out of the no-fly zones, so every waypoint is
        # inside the inclusion fence and outside each exclusion circle.
        for p in traj[periods, i]:
            assert 0 <= p[0] <= 1000 and 0 <= p[1] <= 1000
            for z in zones:
                assert np.hypot(p[0] - z["x"], p[1] - z["y"]) >= z["radius"]
        circles = plan["geoFence"]["circles"]
        assert len(circles) == len(zones)
        for c, z in zip(circles, zones):
            lon, lat, _ = t.transform(z["x"], z["y"], 80.0)
            assert c["circle"]["center"] == pytest.approx([lat, lon], abs=1e-9)
            assert c["circle"]["radius"] == z["radius"] and c["inclusion"] is False
        corners = np.array(plan["geoFence"]["polygons"][0]["polygon"])
        lon, lat, _ = t.transform([0, 0, 1000, 1000], [0, 1000, 1000, 0], [80.0] * 4)
        np.testing.assert_allclose(corners, np.stack([lat, lon], 1), atol=1e-9)
