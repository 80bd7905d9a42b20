//! `skycover mavlink`: the arguments checked and turned into a [`BridgeConfig`], then the
//! bridge run and its summary printed.

use crate::api::fleet::FleetConfig;
use crate::api::ScenarioSpec;
use crate::bridge::{self, BridgeConfig, Planning};
use crate::cli::args::MavlinkArgs;
use crate::io::files::load_scenario;
use crate::model::geodesy::{Geodetic, DEFAULT_FLIGHT_ALTITUDE};
use crate::model::scenario::Scenario;
use crate::model::World;
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;

/// `LAT,LON[,ALT]`.
fn parse_origin(text: &str) -> Result<Geodetic> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if !(2..=3).contains(&parts.len()) {
        bail!("--origin {text:?}: expected LAT,LON or LAT,LON,ALT (degrees, degrees, metres)");
    }
    let num = |s: &str, what: &str| -> Result<f64> {
        s.parse::<f64>()
            .with_context(|| format!("--origin {text:?}: the {what} {s:?} is not a number"))
    };
    let g = Geodetic {
        lat: num(parts[0], "latitude")?,
        lon: num(parts[1], "longitude")?,
        alt: parts
            .get(2)
            .map(|a| num(a, "altitude"))
            .transpose()?
            .unwrap_or(0.0),
        flight_altitude: DEFAULT_FLIGHT_ALTITUDE,
    };
    g.validate()
        .map_err(|(field, msg)| anyhow::anyhow!("--origin {text:?}: {field}: {msg}"))?;
    Ok(g)
}

/// `SYSID=UAV_ID`.
fn parse_vehicle(text: &str) -> Result<(u8, String)> {
    let (sysid, id) = text
        .split_once('=')
        .with_context(|| format!("--vehicle {text:?}: expected SYSID=UAV_ID, as 3=north-1"))?;
    let sysid: u8 = sysid.trim().parse().with_context(|| {
        format!("--vehicle {text:?}: the system id {sysid:?} is not a number in 1-255")
    })?;
    if sysid == 0 {
        bail!("--vehicle {text:?}: system id 0 is the broadcast address, not a vehicle");
    }
    Ok((sysid, id.trim().to_string()))
}

/// Run `skycover mavlink`.
pub fn fly(args: MavlinkArgs) -> Result<()> {
    let scenario = load_scenario(args.scenario.as_deref())?;
    let origin = match (&args.origin, scenario.geodetic) {
        (Some(text), _) => parse_origin(text)?,
        (None, Some(g)) => g,
        (None, None) => bail!(
            "scenario {:?} has no geodetic origin: give --origin LAT,LON (its south-west corner) or a `geodetic` block in the scenario",
            scenario.name
        ),
    };
    let planning = match &args.service {
        Some(url) => {
            crate::io::http::parse_url(url).with_context(|| format!("--service {url:?}"))?;
            // A scenario the service knows by name goes by name; a file goes inline.
            let by_name = match args.scenario.as_deref() {
                None => Some(scenario.name.clone()),
                Some(spec) => Scenario::bundled(spec).map(|_| spec.to_string()),
            };
            let spec = match by_name {
                Some(name) => ScenarioSpec::Name(name),
                None => ScenarioSpec::Inline(serde_json::to_value(scenario.to_file())?),
            };
            Planning::Service {
                url: url.clone(),
                swarm_id: args.swarm_id.clone(),
                token: args.token.clone(),
                scenario: spec,
            }
        }
        None => Planning::Local(crate::planner::bundled_by_name(&args.planner).with_context(
            || {
                format!(
                    "unknown planner {:?}: one of {}, ddpg, or ddpg:<bundled policy>",
                    args.planner,
                    crate::planner::BUILT_IN.join(", ")
                )
            },
        )?),
    };
    let period_s = args.period_s.unwrap_or(scenario.tau);
    if !(period_s.is_finite() && period_s > 0.0) {
        bail!("--period-s must be a positive number of seconds, got {period_s}");
    }
    let mut names = BTreeMap::new();
    for v in &args.vehicles {
        let (sysid, id) = parse_vehicle(v)?;
        if names.insert(sysid, id).is_some() {
            bail!("--vehicle: system id {sysid} is named twice");
        }
    }
    if args.system_id == 0 {
        bail!("--system-id 0 is the broadcast address; pick one no vehicle uses (default 245)");
    }
    if names.contains_key(&args.system_id) {
        bail!(
            "--system-id {} is also named as a vehicle: the bridge ignores its own id",
            args.system_id
        );
    }
    let log: Option<Box<dyn std::io::Write + Send>> = match &args.log {
        Some(path) => {
            if path.exists() && !args.force {
                bail!(
                    "--log {}: the file exists; pass --force to overwrite it",
                    path.display()
                );
            }
            let file = std::fs::File::create(path)
                .with_context(|| format!("cannot create --log {}", path.display()))?;
            Some(Box::new(std::io::BufWriter::new(file)))
        }
        None => None,
    };
    let world = World::new(scenario);
    let fleet = FleetConfig {
        period_s,
        lost_after_periods: args.lost_after_periods,
        samples_per_period: world.scenario.samples_per_period(),
        sink: bridge::fleet_sink(&world, args.sink_vehicle.clone()),
    };
    eprintln!(
        "skycover mavlink: scenario {:?}, planner {}, period {period_s} s, set-points at {} Hz{}; origin {:.7}, {:.7}",
        world.scenario.name,
        args.planner,
        args.setpoint_hz,
        if args.dry_run { ", dry run (nothing is sent but heartbeats)" } else { "" },
        origin.lat,
        origin.lon
    );
    let config = BridgeConfig {
        endpoints: args.connect,
        world,
        origin,
        planning,
        planner_name: args.planner,
        period_s,
        setpoint_hz: args.setpoint_hz,
        periods: args.periods,
        dry_run: args.dry_run,
        fleet,
        names,
        sensor_name: args.sensor_name,
        log,
        finish: args.finish,
        system_id: args.system_id,
        component_id: 190,
        wait_s: args.wait_s,
    };
    let summary = bridge::run(config)?;
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origins_and_vehicle_names_parse_or_say_why_not() {
        let g = parse_origin("47.3977, 8.5456, 488").unwrap();
        assert_eq!((g.lat, g.lon, g.alt), (47.3977, 8.5456, 488.0));
        assert_eq!(parse_origin("1,2").unwrap().alt, 0.0);
        assert!(parse_origin("1")
            .unwrap_err()
            .to_string()
            .contains("LAT,LON"));
        assert!(parse_origin("95,2")
            .unwrap_err()
            .to_string()
            .contains("geodetic.lat"));
        assert!(parse_origin("x,2")
            .unwrap_err()
            .to_string()
            .contains("latitude"));
        assert_eq!(
            parse_vehicle("3=north-1").unwrap(),
            (3, "north-1".to_string())
        );
        assert!(parse_vehicle("3")
            .unwrap_err()
            .to_string()
            .contains("SYSID=UAV_ID"));
        assert!(parse_vehicle("0=a")
            .unwrap_err()
            .to_string()
            .contains("broadcast"));
        assert!(parse_vehicle("300=a")
            .unwrap_err()
            .to_string()
            .contains("1-255"));
    }
}
