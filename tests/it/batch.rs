//! Batch runs (`skycover run` / `skycover merge`): same seed, same reports; shards merge into the
//! unsharded reports byte for byte; merge refuses mixed, overlapping or incomplete shards; the
//! CSVs have the rows and columns they promise; the plots are SVG; unknown planners are named.
//!
//! The tests drive the real binary on tiny inline scenarios (N = 4, 10 periods). A small DDPG
//! policy is trained once (a few episodes, tiny networks) so that a planner that moves the UAVs
//! takes part; `hover` is the other planner.

use skycover::batch::{jittered_start, Shard, JITTER_M};
use skycover::cli::train::{train, TrainOptions};
use skycover::learn::ddpg::DdpgConfig;
use skycover::model::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const BIN: &str = env!("CARGO_BIN_EXE_skycover");

/// Four UAVs close together around the hub (all connected at the start).
const NEAR: &str = r#"{"name": "near", "uav_count": 4, "episode_length": 10,
  "area": {"width": 400, "height": 300}, "r_s": 40, "r_c": 60,
  "field": [{"x": 300, "y": 200, "sigma": 60, "beta": 1}, {"x": 100, "y": 80, "sigma": 40, "beta": 0.6}],
  "no_fly_zones": [{"x": 120, "y": 220, "radius": 30}]}"#;

/// Four UAVs; the last starts 150 m from everyone else (r_c = 60 m): disconnected while hovering.
const FAR: &str = r#"{"name": "far", "episode_length": 10,
  "area": {"width": 400, "height": 300}, "r_s": 40, "r_c": 60,
  "start": {"positions": [{"x": 200, "y": 150}, {"x": 215, "y": 150}, {"x": 185, "y": 150}, {"x": 350, "y": 150}]},
  "field": [{"x": 350, "y": 150, "sigma": 50, "beta": 1}]}"#;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skycover-batch-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A directory with near.json, far.json and policies/tiny.safetensors (N = 4), made once.
fn fixture() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = tmp("fixture");
        std::fs::write(d.join("near.json"), NEAR).unwrap();
        std::fs::write(d.join("far.json"), FAR).unwrap();
        let ddpg = DdpgConfig {
            actor_hidden: vec![16, 16],
            critic_hidden: vec![16, 16],
            warmup_steps: 10,
            batch_size: 8,
            ..DdpgConfig::default()
        };
        let opts = TrainOptions {
            episodes: 3,
            seed: 5,
            out: d.join("policies/tiny.safetensors"),
            run_dir: d.join("train"),
            checkpoint_every: 3,
            reward_scale: 0.01,
            resume: false,
            progress: false,
            shield: true,
            ddpg,
        };
        train(Scenario::from_json(NEAR, "near.json").unwrap(), &opts).unwrap();
        // Not a policy file: must be reported and skipped, not fatal.
        std::fs::write(d.join("policies/broken.safetensors"), b"not a policy").unwrap();
        d
    })
}

fn skycover(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(BIN);
    c.args(args).current_dir(fixture());
    c.env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn ok(args: &[&str]) -> Output {
    let o = skycover(args, &[]);
    assert!(
        o.status.success(),
        "skycover {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn fails(args: &[&str]) -> String {
    let o = skycover(args, &[]);
    assert!(!o.status.success(), "skycover {args:?} should fail");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `skycover run near.json far.json --planners ddpg,hover --episodes 3 --seed SEED` plus extra.
fn batch(out: &Path, seed: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "run",
        "near.json",
        "far.json",
        "--planners",
        "ddpg,hover",
        "--episodes",
        "3",
        "--seed",
        seed,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&read(p)).unwrap()
}

#[test]
fn same_seed_gives_identical_reports_and_another_seed_does_not() {
    let d = tmp("determinism");
    let (a, b, c) = (d.join("a"), d.join("b"), d.join("c"));
    batch(&a, "7", &[]);
    batch(&b, "7", &[]);
    batch(&c, "8", &[]);
    for f in ["summary.md", "episodes.csv", "episodes.json"] {
        assert_eq!(
            read(&a.join(f)),
            read(&b.join(f)),
            "{f} differs between equal runs"
        );
    }
    assert_ne!(read(&a.join("episodes.csv")), read(&c.join("episodes.csv")));
    // Timing stays out of the reports.
    let summary = read(&a.join("summary.md"));
    assert!(
        !summary.contains("plan_ms") && !summary.contains("timing"),
        "{summary}"
    );
    assert!(!read(&a.join("episodes.csv")).contains("plan_ms"));
    assert!(read(&a.join("steps.csv"))
        .lines()
        .next()
        .unwrap()
        .ends_with(",plan_ms"));
}

#[test]
fn summary_has_a_table_per_scenario_with_every_planner() {
    let d = tmp("summary");
    batch(&d, "1", &[]);
    let md = read(&d.join("summary.md"));
    for s in ["## near (N = 4, 10 periods)", "## far (N = 4, 10 periods)"] {
        assert!(md.contains(s), "{md}");
    }
    let header = "| planner | coverage_interest | coverage_area | connected_fraction | lloyd_cost | energy_j | reward | collisions |";
    assert_eq!(md.matches(header).count(), 2, "{md}");
    assert_eq!(md.matches("| ddpg:tiny |").count(), 2, "{md}");
    // The bundled general policy plans any N.
    assert_eq!(md.matches("| ddpg:general |").count(), 2, "{md}");
    assert_eq!(md.matches("| hover |").count(), 2, "{md}");
    // The broken policy file is named, not fatal.
    assert!(md.contains("ddpg:broken: skipped"), "{md}");
    // Hovering costs no energy (docs/model.md Eq. 5-6: e = tau e0 v).
    let hover_row = md.lines().find(|l| l.starts_with("| hover |")).unwrap();
    assert!(hover_row.contains("| 0.00 ± 0.00 |"), "{hover_row}");
}

#[test]
fn csv_files_have_the_promised_rows_and_columns() {
    let d = tmp("csv");
    batch(&d, "3", &[]);
    // ddpg expands to the bundled general policy and the tiny test policy, then hover.
    let (scenarios, planners, episodes, periods) = (2, 3, 3, 10);
    let terms = [
        "reward",
        "interest",
        "spread",
        "connected",
        "energy_j",
        "collisions",
        "coverage_connected",
        "coverage_interest",
        "coverage_area",
        "connected_fraction",
        "lloyd_cost",
    ];
    let steps = read(&d.join("steps.csv"));
    let mut lines = steps.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut expected = vec!["scenario", "planner", "episode", "seed", "period"];
    expected.extend(terms);
    expected.extend(["fallback", "plan_ms"]);
    assert_eq!(header, expected);
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), scenarios * planners * episodes * periods);
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));

    let eps = read(&d.join("episodes.csv"));
    let mut lines = eps.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut expected: Vec<String> = [
        "scenario",
        "planner",
        "episode",
        "seed",
        "periods",
        "episode_reward",
        "fallbacks",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for p in ["mean", "final"] {
        expected.extend(terms.iter().map(|t| format!("{p}_{t}")));
    }
    assert_eq!(header, expected);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), scenarios * planners * episodes);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for r in &rows {
        assert_eq!(r.len(), header.len());
        // Episode k uses seed S + k.
        let k: u64 = r[col("episode")].parse().unwrap();
        assert_eq!(r[col("seed")].parse::<u64>().unwrap(), 3 + k);
        assert_eq!(r[col("periods")], "10");
        if r[col("planner")] == "hover" {
            assert_eq!(r[col("mean_energy_j")].parse::<f64>().unwrap(), 0.0);
            // Hovering UAVs do not move: every period is the same, so mean == final.
            let m: f64 = r[col("mean_coverage_area")].parse().unwrap();
            let f: f64 = r[col("final_coverage_area")].parse().unwrap();
            assert!((m - f).abs() < 1e-12, "{m} vs {f}");
        }
        if r[col("scenario")] == "far" && r[col("planner")] == "hover" {
            // The fourth UAV is ~150 m from the others, r_c = 60 m: C = 3 of N = 4.
            assert_eq!(r[col("mean_connected_fraction")], "0.75");
        }
        if r[col("scenario")] == "near" && r[col("planner")] == "hover" {
            // Within 10 + 5 m of the hub: all within r_c = 60 m of the sink.
            assert_eq!(r[col("mean_connected_fraction")], "1");
        }
    }
    // The trained policy moves the UAVs, hovering does not.
    let energy = |p: &str| -> f64 {
        rows.iter()
            .filter(|r| r[col("planner")] == p)
            .map(|r| r[col("mean_energy_j")].parse::<f64>().unwrap())
            .sum()
    };
    assert!(energy("ddpg:tiny") > 0.0);
    assert_eq!(energy("hover"), 0.0);
    // Episodes start differently (the seeded jitter).
    let hov: Vec<&str> = rows
        .iter()
        .filter(|r| r[col("planner")] == "hover" && r[col("scenario")] == "near")
        .map(|r| r[col("mean_lloyd_cost")])
        .collect();
    assert_eq!(hov.len(), 3);
    assert!(hov[0] != hov[1] && hov[1] != hov[2], "{hov:?}");
    // episodes.json holds the same runs.
    let j = json(&d.join("episodes.json"));
    assert_eq!(j.as_array().unwrap().len(), rows.len());
}

#[test]
fn jitter_stays_within_5_m_inside_the_area_and_keeps_the_sink_at_the_hub() {
    let s = Scenario::from_json(NEAR, "near.json").unwrap();
    let mut any_moved = false;
    for seed in 0..200 {
        let p = jittered_start(&s, seed);
        assert_eq!(p[s.sink], s.hub);
        for (i, (q, q0)) in p.iter().zip(&s.start).enumerate() {
            assert!((q - q0).norm() <= JITTER_M + 1e-12, "seed {seed} UAV {i}");
            assert!(s.area.contains(*q));
            assert!(!s.no_fly_zones.iter().any(|z| z.contains(*q)));
            any_moved |= i != s.sink && (q - q0).norm() > 0.1;
        }
        assert_eq!(
            p,
            jittered_start(&s, seed),
            "seed {seed} is not reproducible"
        );
    }
    assert!(any_moved);
    assert_ne!(jittered_start(&s, 1), jittered_start(&s, 2));
}

#[test]
fn a_start_jitter_of_0_flies_the_scenario_s_own_start_and_20_m_stays_within_20_m() {
    use skycover::batch::jittered_start_within;
    let s = Scenario::from_json(NEAR, "near.json").unwrap();
    let mut own = s.start.clone();
    own[s.sink] = s.hub;
    let mut farthest = 0.0f64;
    for seed in 0..50 {
        assert_eq!(jittered_start_within(&s, seed, 0.0), own, "seed {seed}");
        for (q, q0) in jittered_start_within(&s, seed, 20.0).iter().zip(&s.start) {
            farthest = farthest.max((q - q0).norm());
        }
    }
    assert!(
        farthest <= 20.0 + 1e-12 && farthest > JITTER_M,
        "{farthest}"
    );
    // The command line refuses a negative jitter by name.
    let dir = std::env::temp_dir().join(format!("skycover-jitter-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = crate::common::cli(
        &dir,
        &[
            "run",
            "paper-n20",
            "--planners",
            "hover",
            "--start-jitter=-1",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--start-jitter"),
        "{err}"
    );
}

#[test]
fn two_and_three_shards_merge_into_the_unsharded_reports_byte_for_byte() {
    let d = tmp("shards");
    let whole = d.join("whole");
    batch(&whole, "11", &[]);
    for n in [2usize, 3] {
        let mut dirs = Vec::new();
        for i in 0..n {
            let dir = d.join(format!("n{n}-shard{i}"));
            let o = batch(&dir, "11", &["--shard", &format!("{i}/{n}")]);
            assert!(String::from_utf8_lossy(&o.stderr).contains("raw results"));
            // A shard writes raw results only, and only its runs: j mod n == i.
            assert!(!dir.join("summary.md").exists());
            let runs = json(&dir.join("results.json"));
            let runs = runs.as_array().unwrap();
            assert!(!runs.is_empty());
            assert!(runs
                .iter()
                .all(|r| r["run"].as_u64().unwrap() as usize % n == i));
            dirs.push(dir.to_str().unwrap().to_string());
        }
        let merged = d.join(format!("merged{n}"));
        let mut args = vec!["merge"];
        // Order of the directories does not matter.
        args.extend(dirs.iter().rev().map(String::as_str));
        args.extend(["--out", merged.to_str().unwrap()]);
        ok(&args);
        for f in ["summary.md", "episodes.csv", "episodes.json"] {
            assert_eq!(
                read(&whole.join(f)),
                read(&merged.join(f)),
                "{f}: {n} shards merged differ from the unsharded run"
            );
        }
        assert_eq!(
            read(&whole.join("steps.csv")).lines().count(),
            read(&merged.join("steps.csv")).lines().count()
        );
        assert!(merged.join("plots/far-map-hover.svg").exists());
    }
}

#[test]
fn merge_refuses_missing_overlapping_and_mismatched_shards() {
    let d = tmp("merge-errors");
    let s = |name: &str, seed: &str, shard: &str| -> String {
        let dir = d.join(name);
        batch(&dir, seed, &["--shard", shard]);
        dir.to_str().unwrap().to_string()
    };
    let a0 = s("a0", "1", "0/2");
    let a1 = s("a1", "1", "1/2");
    let b1 = s("b1", "2", "1/2");
    let c1 = s("c1", "1", "1/3");
    let out = d.join("out");
    let out = out.to_str().unwrap();

    let e = fails(&["merge", &a0, "--out", out]);
    assert!(e.contains("missing shards: 1/2"), "{e}");
    let e = fails(&["merge", &a0, &a0, &a1, "--out", out]);
    assert!(e.contains("overlapping shards"), "{e}");
    let e = fails(&["merge", &a0, &b1, "--out", out]);
    assert!(
        e.contains("mismatched options") && e.contains("--seed"),
        "{e}"
    );
    let e = fails(&["merge", &a0, &c1, "--out", out]);
    assert!(
        e.contains("mismatched options") && e.contains("shard counts"),
        "{e}"
    );
    let e = fails(&["merge", &a0, &a1, "--out", &a1]);
    assert!(e.contains("one of the shard directories"), "{e}");
    let e = fails(&["merge", d.to_str().unwrap(), "--out", out]);
    assert!(e.contains("not a batch output directory"), "{e}");
    // A run other than --planners changes a mismatch in planners too.
    let h1 = d.join("h1");
    ok(&[
        "run",
        "near.json",
        "far.json",
        "--planners",
        "hover",
        "--episodes",
        "3",
        "--seed",
        "1",
        "--shard",
        "1/2",
        "--out",
        h1.to_str().unwrap(),
    ]);
    let e = fails(&["merge", &a0, h1.to_str().unwrap(), "--out", out]);
    assert!(e.contains("--planners"), "{e}");
    // And the good pair merges.
    ok(&["merge", &a0, &a1, "--out", out]);
}

#[test]
fn slurm_array_variables_select_the_shard_when_shard_is_absent() {
    let d = tmp("slurm-env");
    let o = skycover(
        &[
            "run",
            "near.json",
            "--planners",
            "hover",
            "--episodes",
            "4",
            "--out",
            d.to_str().unwrap(),
        ],
        &[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = json(&d.join("manifest.json"));
    assert_eq!(m["shard"]["index"], 1);
    assert_eq!(m["shard"]["count"], 2);
    let runs: Vec<u64> = json(&d.join("results.json"))
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["run"].as_u64().unwrap())
        .collect();
    assert_eq!(runs, vec![1, 3]);
}

#[test]
fn shard_syntax_is_checked() {
    assert_eq!("1/4".parse::<Shard>(), Ok(Shard { index: 1, count: 4 }));
    for bad in ["4/4", "0/0", "1", "a/b", "-1/2"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
    let e = fails(&["run", "near.json", "--planners", "hover", "--shard", "2/2"]);
    assert!(e.contains("0 <= I < N"), "{e}");
}

fn is_svg(p: &Path) -> String {
    let s = read(p);
    assert!(
        s.starts_with("<svg"),
        "{} does not start with <svg",
        p.display()
    );
    assert!(
        s.trim_end().ends_with("</svg>"),
        "{} is not closed",
        p.display()
    );
    assert_eq!(s.matches("<svg").count(), 1);
    s
}

#[test]
fn plots_and_maps_are_svg_and_mark_disconnected_uavs() {
    let d = tmp("plots");
    batch(&d, "1", &[]);
    for sc in ["near", "far"] {
        for m in [
            "reward",
            "coverage_interest",
            "coverage_area",
            "connected_fraction",
            "lloyd_cost",
            "energy_j",
            "collisions",
        ] {
            let s = is_svg(&d.join(format!("plots/{sc}-{m}.svg")));
            assert!(s.contains("hover") && s.contains("ddpg:tiny"), "{sc}-{m}");
        }
        for p in ["hover", "ddpg-tiny"] {
            is_svg(&d.join(format!("plots/{sc}-map-{p}.svg")));
        }
    }
    // Disconnected UAVs are red (#E60000): once in the legend, plus once per disconnected UAV.
    let red = |f: &str| read(&d.join(f)).matches("#E60000").count();
    assert_eq!(red("plots/near-map-hover.svg"), 1);
    assert_eq!(red("plots/far-map-hover.svg"), 2);
    // The no-fly zone of `near` is drawn (a black outline), `far` has none.
    let map = read(&d.join("plots/near-map-hover.svg"));
    assert!(map.contains("#3C3C3C"), "no-fly zone fill missing");
    assert!(!read(&d.join("plots/far-map-hover.svg")).contains("#3C3C3C"));
    // The legend names what the map draws: the zone only where there is one.
    for entry in [
        "connected UAV",
        "disconnected UAV",
        "sink",
        "radio link (r_c)",
        "trajectory",
        "sensing disc (r_s)",
        "no-fly zone",
    ] {
        assert!(map.contains(entry), "legend lacks {entry}");
    }
    assert!(!read(&d.join("plots/far-map-hover.svg")).contains("no-fly zone"));
}

#[test]
fn unknown_planner_is_an_error_listing_the_known_ones() {
    let e = fails(&["run", "near.json", "--planners", "hover,astar"]);
    assert!(e.contains("unknown planner \"astar\""), "{e}");
    for k in ["ddpg", "convex", "lloyd", "hover"] {
        assert!(e.contains(k), "{e}");
    }
}

#[test]
fn a_fixed_n_policy_that_does_not_fit_is_skipped_with_a_warning() {
    // No policy fits N = 4: not the bundled ones (N = 15, 20), none in the (empty) folder.
    let d = tmp("no-policies");
    let empty = d.join("empty-policies");
    std::fs::create_dir_all(&empty).unwrap();
    let o = skycover(
        &[
            "run",
            "near.json",
            "--planners",
            "ddpg:paper-n20,hover",
            "--episodes",
            "1",
            "--policies",
            empty.to_str().unwrap(),
            "--out",
            d.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("warning") && e.contains("ddpg:paper-n20: skipped: trained for N = 20"),
        "{e}"
    );
    // Nothing runnable at all is an error.
    let e = fails(&[
        "run",
        "near.json",
        "--planners",
        "ddpg:paper-n20",
        "--policies",
        empty.to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
    ]);
    assert!(e.contains("nothing to run"), "{e}");
    // A folder that is not there is a typo to point out, not a reason to skip.
    let e = fails(&["run", "near.json", "--policies", "/nonexistent/pol"]);
    assert!(
        e.contains("--policies /nonexistent/pol: not a directory"),
        "{e}"
    );
}

#[test]
fn healthcheck_passes_on_2xx_and_fails_otherwise() {
    use std::io::{Read, Write};
    use std::net::TcpListener;
    let serve = |status: &'static str| -> String {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap();
        std::thread::spawn(move || {
            if let Ok((mut s, _)) = l.accept() {
                let mut req = Vec::new();
                let mut buf = [0u8; 1024];
                while !req.windows(4).any(|w| w == b"\r\n\r\n") {
                    match s.read(&mut buf) {
                        Ok(0) | Err(_) => break,
                        Ok(k) => req.extend_from_slice(&buf[..k]),
                    }
                }
                assert!(req.starts_with(b"GET /healthz HTTP/1.1\r\n"));
                let _ = write!(s, "HTTP/1.1 {status}\r\nContent-Length: 0\r\n\r\n");
            }
        });
        format!("http://{addr}/healthz")
    };
    ok(&["healthcheck", "--url", &serve("200 OK")]);
    let e = fails(&["healthcheck", "--url", &serve("503 Service Unavailable")]);
    assert!(e.contains("503"), "{e}");
    // Nothing listening.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    fails(&[
        "healthcheck",
        "--url",
        &format!("http://127.0.0.1:{port}/healthz"),
        "--timeout",
        "1",
    ]);
    let e = fails(&["healthcheck", "--url", "https://example.com/"]);
    assert!(e.contains("http://"), "{e}");
}

#[test]
fn summary_cells_are_mean_and_sample_std_of_the_episode_means_in_episodes_csv() {
    let d = tmp("summary-values");
    batch(&d, "4", &[]);
    let csv = read(&d.join("episodes.csv"));
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let md = read(&d.join("summary.md"));
    // The `near` table comes first.
    let near = &md[md.find("## near").unwrap()..md.find("## far").unwrap()];
    for planner in ["ddpg:tiny", "hover"] {
        let xs: Vec<f64> = rows
            .iter()
            .filter(|r| r[col("scenario")] == "near" && r[col("planner")] == planner)
            .map(|r| r[col("mean_coverage_interest")].parse().unwrap())
            .collect();
        assert_eq!(xs.len(), 3);
        // Written out independently: mean and the n - 1 standard deviation.
        let m = (xs[0] + xs[1] + xs[2]) / 3.0;
        let s = (((xs[0] - m).powi(2) + (xs[1] - m).powi(2) + (xs[2] - m).powi(2)) / 2.0).sqrt();
        let cell = format!("| {planner} | {m:.4} ± {s:.4} |");
        assert!(near.contains(&cell), "{cell} not in\n{near}");
    }
    assert_eq!(
        skycover::batch::mean_std(&[1.0, 2.0, 3.0, 4.0]),
        (2.5, (5.0f64 / 3.0).sqrt())
    );
}

/// The noise options of the noise-robustness test.
const NOISE: &[&str] = &[
    "--position-noise",
    "0,8",
    "--sensed-noise",
    "0.2",
    "--telemetry-loss",
    "0.25",
];

#[test]
fn noise_runs_are_scored_on_the_truth_and_reported_per_level() {
    // Hover ignores what it is told, so at any noise level the true swarm never moves and every
    // true figure equals the noise-free run's: the noise must reach only the planner's view.
    let out = tmp("noise");
    batch(&out, "3", NOISE);
    let csv = read(&out.join("episodes.csv"));
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 2 scenarios x 3 planners (ddpg:general, ddpg:tiny, hover) x 3 levels (noise-free added
    // first) x 3 episodes.
    assert_eq!(rows.len(), 2 * 3 * 3 * 3, "{csv}");
    let hover: Vec<&Vec<&str>> = rows
        .iter()
        .filter(|r| r[col("planner")].starts_with("hover ["))
        .collect();
    assert_eq!(hover.len(), 2 * 3 * 3);
    for r in &hover {
        let clean = hover
            .iter()
            .find(|c| {
                c[col("scenario")] == r[col("scenario")]
                    && c[col("episode")] == r[col("episode")]
                    && c[col("position_noise_m")] == "0"
                    && c[col("telemetry_loss")] == "0"
            })
            .unwrap();
        for m in [
            "mean_coverage_interest",
            "mean_connected_fraction",
            "mean_energy_j",
        ] {
            assert_eq!(r[col(m)], clean[col(m)], "{m} of {r:?}");
        }
        // far.json's last UAV is 150 m from the rest (r_c = 60 m): cut off all 10 periods.
        if r[col("scenario")] == "far" {
            assert_eq!(r[col("periods_cut_off")], "10");
            assert_eq!(r[col("longest_lost")], "10");
        } else {
            assert_eq!(r[col("periods_cut_off")], "0");
        }
    }
    let summary = read(&out.join("summary.md"));
    assert!(
        summary.contains("| planner | position noise (m) |"),
        "{summary}"
    );
    assert!(summary.contains("| hover | 8 | 0.2 | 0.25 |"), "{summary}");
    // Same seed, same reports.
    let again = tmp("noise-again");
    batch(&again, "3", NOISE);
    assert_eq!(read(&again.join("episodes.csv")), csv);
    // Out-of-range levels are refused, naming the option.
    let err = fails(&["run", "near.json", "--telemetry-loss", "1.5"]);
    assert!(err.contains("--telemetry-loss"), "{err}");
    let err = fails(&["run", "near.json", "--position-noise=-1"]);
    assert!(err.contains("--position-noise"), "{err}");
}
