//! Geodetic anchoring: the scenario's local frame (x east, y north, metres) placed on the Earth.
//!
//! A scenario may carry a geodetic origin ([`Geodetic`]): the WGS84 latitude, longitude and
//! ellipsoidal height of the local frame's origin (x = 0, y = 0, the area's south-west corner)
//! at ground level, and the altitude the swarm flies at above it. A local position (x, y) at the
//! flight altitude is the point (east, north, up) = (x, y, flight altitude) of the local
//! east-north-up tangent frame at the origin; it is converted exactly (no flat-Earth
//! approximation) through Earth-centred Earth-fixed coordinates (ECEF) to WGS84 latitude,
//! longitude and ellipsoidal height:
//!
//! - geodetic to ECEF: `X = (N + h) cos(lat) cos(lon)`, `Y = (N + h) cos(lat) sin(lon)`,
//!   `Z = (N (1 - e^2) + h) sin(lat)`, with `N = a / sqrt(1 - e^2 sin^2(lat))`;
//! - ENU to ECEF: the origin's ECEF point plus `e * east + n * north + u * up`, where
//!   `e = (-sin lon, cos lon, 0)`, `n = (-sin lat cos lon, -sin lat sin lon, cos lat)` and
//!   `u = (cos lat cos lon, cos lat sin lon, sin lat)`;
//! - ECEF to geodetic: Bowring's formula refined by fixed-point iteration until the latitude
//!   changes by less than 1e-14 rad (well below a millimetre).

use crate::model::field::Vec2;
use serde::{Deserialize, Serialize};

/// WGS84 semi-major axis a (m).
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS84 flattening f.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// Default flight altitude above the origin (m) when a scenario's `geodetic` gives none.
pub const DEFAULT_FLIGHT_ALTITUDE: f64 = 50.0;

/// Where a scenario lies on the Earth and how high its swarm flies (`geodetic` in a scenario).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geodetic {
    /// WGS84 latitude of the local origin (degrees north), in (-90, 90). Required.
    pub lat: f64,
    /// WGS84 longitude of the local origin (degrees east), in [-180, 180]. Required.
    pub lon: f64,
    /// Ellipsoidal height of the ground at the local origin (m above the WGS84 ellipsoid).
    /// Default 0.
    #[serde(default)]
    pub alt: f64,
    /// Altitude the swarm flies at, above the origin (m), > 0. Default 50.
    #[serde(default = "default_flight_altitude")]
    pub flight_altitude: f64,
}

fn default_flight_altitude() -> f64 {
    DEFAULT_FLIGHT_ALTITUDE
}

/// A WGS84 position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatLonAlt {
    /// Latitude (degrees north).
    pub lat: f64,
    /// Longitude (degrees east), in (-180, 180].
    pub lon: f64,
    /// Height above the WGS84 ellipsoid (m).
    pub alt: f64,
}

impl Geodetic {
    /// Check every value; the message names the field under `geodetic.`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let bad = |f: &str, m: String| Err((format!("geodetic.{f}"), m));
        if !(self.lat.is_finite() && self.lat > -90.0 && self.lat < 90.0) {
            return bad(
                "lat",
                format!("expected a latitude in (-90, 90) degrees, got {}", self.lat),
            );
        }
        if !(self.lon.is_finite() && (-180.0..=180.0).contains(&self.lon)) {
            return bad(
                "lon",
                format!(
                    "expected a longitude in [-180, 180] degrees, got {}",
                    self.lon
                ),
            );
        }
        if !(self.alt.is_finite() && (-12_000.0..=100_000.0).contains(&self.alt)) {
            return bad(
                "alt",
                format!(
                    "expected an ellipsoidal height in [-12000, 100000] m, got {}",
                    self.alt
                ),
            );
        }
        if !(self.flight_altitude.is_finite()
            && self.flight_altitude > 0.0
            && self.flight_altitude <= 100_000.0)
        {
            return bad(
                "flight_altitude",
                format!(
                    "expected a flight altitude in (0, 100000] m above the origin, got {}",
                    self.flight_altitude
                ),
            );
        }
        Ok(())
    }

    /// The WGS84 position of local point `p` at `up` metres above the origin's tangent plane.
    pub fn to_wgs84_at(&self, p: Vec2, up: f64) -> LatLonAlt {
        let (lat0, lon0) = (self.lat.to_radians(), self.lon.to_radians());
        let o = ecef(lat0, lon0, self.alt);
        let (sl, cl) = lat0.sin_cos();
        let (so, co) = lon0.sin_cos();
        let x = o[0] - so * p.x - sl * co * p.y + cl * co * up;
        let y = o[1] + co * p.x - sl * so * p.y + cl * so * up;
        let z = o[2] + cl * p.y + sl * up;
        let (lat, lon, alt) = geodetic(x, y, z);
        LatLonAlt {
            lat: lat.to_degrees(),
            lon: lon.to_degrees(),
            alt,
        }
    }

    /// The WGS84 position of local point `p` at the flight altitude.
    pub fn to_wgs84(&self, p: Vec2) -> LatLonAlt {
        self.to_wgs84_at(p, self.flight_altitude)
    }

    /// The inverse of [`Geodetic::to_wgs84_at`]: the local point (x east, y north, m) of a
    /// WGS84 position, and its height above the origin's tangent plane (m). Exact, through
    /// ECEF: the point's offset from the origin projected on the east, north and up axes.
    pub fn to_local(&self, at: LatLonAlt) -> (Vec2, f64) {
        let (lat0, lon0) = (self.lat.to_radians(), self.lon.to_radians());
        let o = ecef(lat0, lon0, self.alt);
        let q = ecef(at.lat.to_radians(), at.lon.to_radians(), at.alt);
        let d = [q[0] - o[0], q[1] - o[1], q[2] - o[2]];
        let (sl, cl) = lat0.sin_cos();
        let (so, co) = lon0.sin_cos();
        let east = -so * d[0] + co * d[1];
        let north = -sl * co * d[0] - sl * so * d[1] + cl * d[2];
        let up = cl * co * d[0] + cl * so * d[1] + sl * d[2];
        (Vec2::new(east, north), up)
    }
}

fn e2() -> f64 {
    WGS84_F * (2.0 - WGS84_F)
}

/// ECEF coordinates (m) of a geodetic point (radians, m).
fn ecef(lat: f64, lon: f64, h: f64) -> [f64; 3] {
    let (sl, cl) = lat.sin_cos();
    let n = WGS84_A / (1.0 - e2() * sl * sl).sqrt();
    [
        (n + h) * cl * lon.cos(),
        (n + h) * cl * lon.sin(),
        (n * (1.0 - e2()) + h) * sl,
    ]
}

/// Geodetic latitude, longitude (radians) and ellipsoidal height (m) of an ECEF point.
fn geodetic(x: f64, y: f64, z: f64) -> (f64, f64, f64) {
    let e2 = e2();
    let b = WGS84_A * (1.0 - WGS84_F);
    let ep2 = (WGS84_A * WGS84_A - b * b) / (b * b);
    let p = x.hypot(y);
    let lon = y.atan2(x);
    // Bowring's starting value, then fixed-point iteration on the latitude.
    let th = (z * WGS84_A).atan2(p * b);
    let (st, ct) = th.sin_cos();
    let mut lat = (z + ep2 * b * st * st * st).atan2(p - e2 * WGS84_A * ct * ct * ct);
    let mut h = 0.0;
    for _ in 0..10 {
        let sl = lat.sin();
        let n = WGS84_A / (1.0 - e2 * sl * sl).sqrt();
        h = if lat.cos().abs() > 1e-10 {
            p / lat.cos() - n
        } else {
            z.abs() - b
        };
        let next = z.atan2(p * (1.0 - e2 * n / (n + h)));
        let done = (next - lat).abs() < 1e-14;
        lat = next;
        if done {
            break;
        }
    }
    (lat, lon, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(lat: f64, lon: f64, alt: f64) -> LatLonAlt {
        LatLonAlt { lat, lon, alt }
    }

    #[test]
    fn to_local_at_the_equator_matches_the_chord_by_hand() {
        // Origin (0, 0, 0): ECEF (a, 0, 0). A point 0.001 degrees east on the equator is at
        // ECEF (a cos d, a sin d, 0): east = a sin d = 111.3195 m, up = a cos d - a.
        let g = Geodetic {
            lat: 0.0,
            lon: 0.0,
            alt: 0.0,
            flight_altitude: 50.0,
        };
        let d = 0.001f64.to_radians();
        let (p, up) = g.to_local(at(0.0, 0.001, 0.0));
        assert!((p.x - WGS84_A * d.sin()).abs() < 1e-6, "{p:?}");
        assert!((p.x - 111.3195).abs() < 1e-4, "{p:?}");
        assert!(p.y.abs() < 1e-6, "{p:?}");
        assert!((up - WGS84_A * (d.cos() - 1.0)).abs() < 1e-6, "{up}");
        // Straight up: 100 m above the origin is up = 100.
        let (p, up) = g.to_local(at(0.0, 0.0, 100.0));
        assert!(p.x.abs() < 1e-9 && p.y.abs() < 1e-9 && (up - 100.0).abs() < 1e-9);
    }

    #[test]
    fn to_local_inverts_to_wgs84() {
        let g = Geodetic {
            lat: 47.3977,
            lon: 8.5456,
            alt: 488.0,
            flight_altitude: 50.0,
        };
        for (x, y, h) in [
            (0.0, 0.0, 50.0),
            (1000.0, 1000.0, 50.0),
            (-250.5, 3200.0, 120.0),
        ] {
            let (p, up) = g.to_local(g.to_wgs84_at(Vec2::new(x, y), h));
            assert!(
                (p.x - x).abs() < 1e-6 && (p.y - y).abs() < 1e-6,
                "{p:?} for {x}, {y}"
            );
            assert!((up - h).abs() < 1e-6, "{up} for {h}");
        }
    }
}
