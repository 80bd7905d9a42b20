//! The general swarm policy: its training shell (rounds, checkpoints, resume, refusals), the
//! projection it flies through, and the bundled policy on swarms of sizes it never saw.

use crate::common;
use common::cli;
use skycover::learn::env::general::{encode, FEATURES};
use skycover::model::connectivity::reach;
use skycover::model::field::Vec2;
use skycover::model::scenario::{Scenario, StartFile};
use skycover::model::swarm::Command;
use skycover::model::{SwarmState, World};
use skycover::planner::general::{project_onto_tree, random_world, GeneralPolicy};
use skycover::planner::Planner;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skycover-general-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const TINY: &[&str] = &[
    "train-general",
    "--episodes",
    "2",
    "--periods",
    "6",
    "--n-min",
    "4",
    "--n-max",
    "9",
    "--epochs",
    "2",
    "--validation",
    "1",
    "--hidden",
    "16",
];

fn run_tiny(dir: &Path, rounds: &str, extra: &[&str]) -> std::process::Output {
    let mut args = TINY.to_vec();
    args.extend(["--rounds", rounds]);
    args.extend(extra);
    cli(dir, &args)
}

#[test]
fn a_resumed_run_ends_with_the_policy_of_an_uninterrupted_one() {
    let dir = tmp("resume");
    let whole = run_tiny(&dir, "3", &["--out", "whole/general.safetensors"]);
    assert!(
        whole.status.success(),
        "{}",
        String::from_utf8_lossy(&whole.stderr)
    );
    let first = run_tiny(&dir, "2", &["--out", "split/general.safetensors"]);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let rounds = std::fs::read_to_string(dir.join("split/general.train/rounds.csv")).unwrap();
    assert_eq!(
        rounds.lines().count(),
        3,
        "header and two rounds:\n{rounds}"
    );
    let rest = run_tiny(
        &dir,
        "3",
        &["--out", "split/general.safetensors", "--resume"],
    );
    let err = String::from_utf8_lossy(&rest.stderr);
    assert!(rest.status.success(), "{err}");
    assert!(err.contains("resuming at round 2 of 3"), "{err}");
    let a = std::fs::read(dir.join("whole/general.safetensors")).unwrap();
    let b = std::fs::read(dir.join("split/general.safetensors")).unwrap();
    assert!(
        a == b,
        "the resumed run's policy differs from the uninterrupted run's"
    );
    let p = GeneralPolicy::from_bytes("ddpg:general", &a).unwrap();
    assert_eq!(p.metadata()["train.rounds"], "3");
    // The curve's rows are the uninterrupted run's too (but for their wall times).
    let strip = |s: String| -> Vec<String> {
        s.lines()
            .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string())
            .collect()
    };
    assert_eq!(
        strip(std::fs::read_to_string(dir.join("whole/general.train/rounds.csv")).unwrap()),
        strip(std::fs::read_to_string(dir.join("split/general.train/rounds.csv")).unwrap())
    );
}

const FINETUNE: &[&str] = &[
    "--finetune-block",
    "2",
    "--finetune-updates",
    "5",
    "--finetune-warmup",
    "10",
    "--finetune-demo-episodes",
    "2",
];

fn run_finetune(dir: &Path, out: &str, episodes: &str, resume: bool) -> std::process::Output {
    let mut extra = FINETUNE.to_vec();
    extra.extend(["--out", out, "--finetune-episodes", episodes]);
    if resume {
        extra.push("--resume");
    }
    let o = run_tiny(dir, "2", &extra);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

#[test]
fn a_run_interrupted_during_fine_tuning_ends_with_the_uninterrupted_run_s_policy() {
    let dir = tmp("finetune");
    run_finetune(&dir, "whole/p.safetensors", "4", false);
    // Stopped after the first fine-tuning block, and stopped before fine-tuning began.
    run_finetune(&dir, "split/p.safetensors", "2", false);
    run_finetune(&dir, "split/p.safetensors", "4", true);
    run_finetune(&dir, "late/p.safetensors", "0", false);
    run_finetune(&dir, "late/p.safetensors", "4", true);
    let whole = std::fs::read(dir.join("whole/p.safetensors")).unwrap();
    for other in ["split", "late"] {
        let b = std::fs::read(dir.join(format!("{other}/p.safetensors"))).unwrap();
        assert!(whole == b, "the {other} run's policy differs");
    }
    let csv = std::fs::read_to_string(dir.join("whole/p.train/rounds.csv")).unwrap();
    let stages: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(stages, ["bc", "dagger", "finetune", "finetune"], "{csv}");
    // The policy written is the row of the best validation coverage, as summary.json says.
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("whole/p.train/summary.json")).unwrap(),
    )
    .unwrap();
    let coverage = |l: &str| l.split(',').nth(3).unwrap().parse::<f64>().unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    let best = (1..rows.len())
        .filter(|&k| k == 1 || rows[k].contains(",finetune,"))
        .fold(1, |b, k| {
            if coverage(rows[k]) > coverage(rows[b]) {
                k
            } else {
                b
            }
        });
    let selected = summary["selected"].as_str().unwrap();
    assert!(
        selected.starts_with(&format!("{best} (")),
        "{selected} vs row {best}"
    );
    assert_eq!(summary["finetune_episodes"], 4);
    let p = GeneralPolicy::from_bytes("ddpg:general", &whole).unwrap();
    let stages = &p.metadata()["train.stages"];
    assert_eq!(
        stages.contains("fine-tuning"),
        best > 1,
        "{stages} (selected {selected})"
    );
    // Fine-tuning's options cannot change on resume, and --rounds cannot grow once it began.
    let mut extra = FINETUNE.to_vec();
    extra.extend([
        "--out",
        "whole/p.safetensors",
        "--finetune-episodes",
        "6",
        "--finetune-noise",
        "0.3",
        "--resume",
    ]);
    let o = run_tiny(&dir, "2", &extra);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("finetune.noise 0.1 (this run: 0.3)"),
        "{err}"
    );
    let extra: Vec<&str> = extra
        .into_iter()
        .filter(|a| *a != "--finetune-noise" && *a != "0.3")
        .collect();
    let o = run_tiny(&dir, "3", &extra);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("--rounds cannot grow"),
        "{err}"
    );
    let o = run_tiny(
        &dir,
        "1",
        &["--out", "g.safetensors", "--finetune-gamma", "1"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("--finetune-gamma"),
        "{err}"
    );
}

#[test]
fn training_refuses_to_overwrite_and_to_resume_with_other_options() {
    let dir = tmp("refuse");
    let ok = run_tiny(&dir, "1", &["--out", "p.safetensors"]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let again = run_tiny(&dir, "1", &["--out", "p.safetensors"]);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(!again.status.success() && err.contains("--force"), "{err}");
    let mut other = TINY.to_vec();
    other.extend(["--rounds", "2", "--out", "p.safetensors", "--resume"]);
    let i = other.iter().position(|a| *a == "16").unwrap();
    other[i] = "24";
    let changed = cli(&dir, &other);
    let err = String::from_utf8_lossy(&changed.stderr);
    assert!(
        !changed.status.success() && err.contains("hidden 16 (this run: 24)"),
        "{err}"
    );
    let bad = run_tiny(&dir, "1", &["--out", "q.safetensors", "--n-min", "1"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("--n-min"), "{err}");
}

fn state(world: &World, positions: Vec<Vec2>) -> SwarmState {
    SwarmState {
        ids: (0..positions.len()).map(|i| format!("u{i}")).collect(),
        sensed: positions.iter().map(|p| world.sensed_at(*p)).collect(),
        positions,
        sink: 0,
    }
}

#[test]
fn the_projection_shortens_only_what_is_too_long() {
    // paper-n20: r_c 160, link margin 10 (r_plan 150), v_max 20, tau 1; the sink is fixed.
    let world = World::new(Scenario::embedded_default());
    let h = world.scenario.hub;
    let east = Command {
        speed: 20.0,
        heading: 0.0,
    };
    // Sink, a 140 m east of it, b 140 m east of a; both commanded 20 m east.
    let p = vec![h, h + Vec2::new(140.0, 0.0), h + Vec2::new(280.0, 0.0)];
    let out = project_onto_tree(&world, &p, &[Command::HOVER, east, east], 0);
    // The projection holds links 0.4 of the 10 m margin inside r_plan: 146 m (less the 1e-5
    // numerical shrink). a may end 146 m from the fixed sink: 6 m of flight; b, 140 m behind
    // a, ends the same 146 m from a: 12 m of its 20.
    let bound = (150.0 - 0.4 * 10.0) * (1.0 - 1e-5);
    assert!(
        (out[1].speed - (bound - 140.0)).abs() < 1e-5,
        "{:?}",
        out[1]
    );
    assert!(out[1].heading.abs() < 1e-9);
    assert!(
        (out[2].speed - (2.0 * bound - 280.0)).abs() < 1e-5,
        "{:?}",
        out[2]
    );
    assert_eq!(out[0], Command::HOVER);
    // Moves that break nothing are left alone.
    let west = Command {
        speed: 20.0,
        heading: std::f64::consts::PI,
    };
    let kept = project_onto_tree(&world, &p, &[Command::HOVER, west, west], 0);
    assert!((kept[1].speed - 20.0).abs() < 1e-6 && (kept[2].speed - 20.0).abs() < 1e-6);
    assert!((kept[1].heading - std::f64::consts::PI).abs() < 1e-9);
}

#[test]
fn the_bundled_policy_keeps_swarms_it_never_saw_connected_and_spreads_them() {
    let (stem, bytes) = skycover::planner::general::BUNDLED_GENERAL;
    let policy = GeneralPolicy::from_bytes(stem, bytes).unwrap();
    // Held-out generator seeds (the report's range), sizes inside and beyond training's 10..200.
    for n in [12, 75, 300] {
        let world = random_world(n, 9_500_000 + n as u64, 60);
        let s = &world.scenario;
        let mut st = state(&world, s.start.clone());
        let start_cov = world.grid.coverage(&st.positions, s.r_s).coverage_interest;
        for _ in 0..60 {
            let plan = policy.plan(&world, &st).unwrap();
            let moved = world.step(&st.positions, &plan.commands, st.sink);
            assert!(
                reach(&moved.positions, s.r_c, st.sink)
                    .iter()
                    .all(|r| r.connected),
                "N = {n}: a UAV was cut off"
            );
            st.positions = moved.positions;
            st.sensed = moved.sensed;
        }
        let cov = world.grid.coverage(&st.positions, s.r_s).coverage_interest;
        // Hovering on the 10 m start ring covers a few per cent at most; spread, the swarm
        // covers several times that.
        assert!(
            cov > 3.0 * start_cov,
            "N = {n}: coverage {cov} from {start_cov}"
        );
    }
}

#[test]
fn features_do_not_depend_on_the_area_s_scale_where_the_model_does_not() {
    // Double every length of a scenario (area, field, r_s, r_c, margin, v_max): the features,
    // all scale-free, stay the same.
    let base = random_world(20, 42, 10).scenario;
    let mut file = base.to_file();
    let k = 2.0;
    let area = file.area.as_mut().unwrap();
    area.width *= k;
    area.height *= k;
    for b in file.field.as_mut().unwrap() {
        b.x *= k;
        b.y *= k;
        b.sigma *= k;
    }
    for key in [&mut file.r_s, &mut file.r_c, &mut file.v_max] {
        *key = key.map(|v| v * k);
    }
    file.link_margin = Some(base.link_margin * k);
    file.metrics.as_mut().unwrap().cell = Some(base.cell * k);
    if let Some(h) = file.hub.as_mut() {
        h.x *= k;
        h.y *= k;
    }
    file.start = Some(StartFile::Ring { radius: 10.0 * k });
    let scaled = Scenario::resolve(file, "scaled").unwrap();
    let (w1, w2) = (World::new(base), World::new(scaled));
    let p1: Vec<Vec2> = (0..20)
        .map(|i| w1.scenario.hub + Vec2::new(37.0 * (i % 5) as f64, 41.0 * (i / 5) as f64))
        .collect();
    let p2: Vec<Vec2> = p1
        .iter()
        .map(|p| w2.scenario.hub + (p - w1.scenario.hub) * k)
        .collect();
    let (f1, f2) = (encode(&w1, &state(&w1, p1)), encode(&w2, &state(&w2, p2)));
    assert_eq!(f1.len(), 20 * FEATURES);
    for (i, (a, b)) in f1.iter().zip(&f2).enumerate() {
        assert!(
            (a - b).abs() < 1e-3,
            "feature {} of UAV {}: {a} vs {b}",
            i % FEATURES,
            i / FEATURES
        );
    }
}

#[test]
fn a_blind_run_trains_on_beliefs_and_says_so_in_the_policy() {
    let dir = tmp("blind");
    let ok = run_tiny(
        &dir,
        "2",
        &["--out", "b.safetensors", "--field-knowledge", "sensed"],
    );
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let bytes = std::fs::read(dir.join("b.safetensors")).unwrap();
    let (_, meta) = skycover::learn::checkpoint::decode_policy(&bytes).unwrap();
    assert_eq!(meta["train.field_knowledge"], "sensed");
    assert_eq!(meta["train.expert_sees"], "belief");
    // A known-field run's metadata is what it always was: no such keys.
    let known = run_tiny(&dir, "1", &["--out", "k.safetensors"]);
    assert!(known.status.success());
    let (_, meta) = skycover::learn::checkpoint::decode_policy(
        &std::fs::read(dir.join("k.safetensors")).unwrap(),
    )
    .unwrap();
    assert!(!meta.contains_key("train.field_knowledge"));
    refused(
        &dir,
        &[
            (&["--field-knowledge", "prior"], "known or sensed"),
            (
                &["--field-knowledge", "sensed", "--finetune-episodes", "2"],
                "--finetune-episodes needs",
            ),
        ],
    );
}

#[test]
fn the_bundled_policy_flies_a_field_it_is_not_told_with_its_blind_network() {
    use skycover::model::belief::{EpisodeBelief, FieldKnowledge};
    let (stem, bytes) = skycover::planner::general::BUNDLED_GENERAL;
    let known_only = GeneralPolicy::from_bytes(stem, bytes).unwrap();
    // `ddpg:general` as the service and batch runs load it: with its network for beliefs.
    let policy = skycover::planner::ddpg::bundled()
        .into_iter()
        .find_map(|p| match p {
            skycover::planner::ddpg::LoadedPolicy::General(g) => Some(g),
            _ => None,
        })
        .expect("a bundled general policy");
    assert!(policy.blind_metadata().is_some());
    // Held-out generator seeds (the generalisation report's range).
    for n in [15, 60] {
        let mut world = random_world(n, 9_600_000 + n as u64, 60);
        // Knowing the field, the two are the same policy.
        let st = state(&world, world.scenario.start.clone());
        assert_eq!(
            policy.plan(&world, &st).unwrap().commands,
            known_only.plan(&world, &st).unwrap().commands
        );
        world.scenario.field_knowledge = FieldKnowledge::Sensed;
        let s = world.scenario.clone();
        let mut st = state(&world, s.start.clone());
        let mut belief = EpisodeBelief::new(&world, &st).unwrap();
        let start_cov = world.grid.coverage(&st.positions, s.r_s).coverage_interest;
        let mut differs = false;
        for _ in 0..60 {
            let seen = belief.planning_world(&world);
            let plan = policy.plan(&seen, &st).unwrap();
            differs |= plan.commands != known_only.plan(&seen, &st).unwrap().commands;
            let moved = world.step(&st.positions, &plan.commands, st.sink);
            assert!(
                reach(&moved.positions, s.r_c, st.sink)
                    .iter()
                    .all(|r| r.connected),
                "N = {n}: a UAV was cut off"
            );
            belief.observe(&world, &st.positions, &moved.positions, &moved.sensed);
            st.positions = moved.positions;
            st.sensed = moved.sensed;
        }
        assert!(differs, "N = {n}: the blind network was never used");
        // Scored on the true field: spread from the start ring over what it found.
        let cov = world.grid.coverage(&st.positions, s.r_s).coverage_interest;
        assert!(
            cov > 3.0 * start_cov,
            "N = {n}: coverage {cov} from {start_cov}"
        );
    }
}

#[test]
fn a_run_on_the_stronger_expert_with_zones_says_so_and_its_policy_reads_the_zone_features() {
    let dir = tmp("expert");
    let recipe = "--expert convex-disc --zone-share 1 --km-share 1 --ring-share 0.5 --small-weight 3 --deadband 0.1";
    let mut args = vec!["--out", "z.safetensors"];
    args.extend(recipe.split(' '));
    let ok = run_tiny(&dir, "2", &args);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let bytes = std::fs::read(dir.join("z.safetensors")).unwrap();
    let (actor, meta) = skycover::learn::checkpoint::decode_policy(&bytes).unwrap();
    assert_eq!(actor.in_dim(), FEATURES);
    assert_eq!(meta["train.expert"], "convex-disc");
    assert_eq!(meta["serve.deadband"], "0.1");
    assert_eq!(meta["encoding"], skycover::planner::general::ENCODING);
    let p = GeneralPolicy::from_bytes("ddpg:z", &bytes).unwrap();
    assert!(
        p.description().contains("imitation of convex-disc"),
        "{}",
        p.description()
    );
    refused(
        &dir,
        &[
            (&["--zone-share", "1.5"], "--zone-share"),
            (&["--ring-share=-0.1"], "--ring-share"),
            (&["--deadband", "1"], "--deadband"),
            (&["--small-weight", "0"], "--small-weight"),
        ],
    );
}

/// Each one-round run with these extra options fails, saying what its message should.
fn refused(dir: &Path, cases: &[(&[&str], &str)]) {
    for (extra, says) in cases {
        let mut args = vec!["--out", "r.safetensors"];
        args.extend(*extra);
        let bad = run_tiny(dir, "1", &args);
        let err = String::from_utf8_lossy(&bad.stderr);
        assert!(!bad.status.success() && err.contains(says), "{err}");
    }
}
