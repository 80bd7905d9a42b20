//! Training: resume gives the uninterrupted run bit for bit, kills never corrupt a checkpoint or
//! a policy, policies refuse swarms of another size, and the file is plain safetensors.

use crate::common;
use common::cli;
use skycover::api::{SwarmState, UavState};
use skycover::cli::train::{train, TrainOptions};
use skycover::learn::checkpoint::decode_state;
use skycover::learn::ddpg::DdpgConfig;
use skycover::model::scenario::Scenario;
use skycover::model::World;
use skycover::planner::ddpg::DdpgPolicy;
use skycover::planner::Planner;
use std::path::{Path, PathBuf};

/// A small, fast scenario: 4 UAVs, 15-period episodes.
fn small() -> Scenario {
    let text = r#"{"name": "small", "uav_count": 4, "episode_length": 15, "area": {"width": 400, "height": 400},
                   "field": [{"x": 300, "y": 250, "sigma": 60, "beta": 1}], "reward": {"mode": "coverage"}}"#;
    Scenario::from_json(text, "small.json").unwrap()
}

fn small_ddpg() -> DdpgConfig {
    DdpgConfig {
        actor_hidden: vec![16, 16],
        critic_hidden: vec![16, 16],
        warmup_steps: 20,
        batch_size: 8,
        ..DdpgConfig::default()
    }
}

fn opts(dir: &Path, episodes: u64, resume: bool) -> TrainOptions {
    TrainOptions {
        episodes,
        seed: 3,
        out: dir.join("policy.safetensors"),
        run_dir: dir.join("run"),
        checkpoint_every: 2,
        reward_scale: 0.01,
        resume,
        progress: false,
        shield: true,
        ddpg: small_ddpg(),
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skycover-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn resume_continues_the_uninterrupted_run_bit_for_bit() {
    let a = tmp("straight");
    train(small(), &opts(&a, 6, false)).unwrap();
    let b = tmp("resumed");
    train(small(), &opts(&b, 4, false)).unwrap();
    // Without --resume an existing checkpoint is never overwritten.
    let e = train(small(), &opts(&b, 6, false)).unwrap_err().to_string();
    assert!(e.contains("--resume"), "{e}");
    train(small(), &opts(&b, 6, true)).unwrap();
    for f in [
        "policy.safetensors",
        "run/episodes.csv",
        "run/checkpoint.safetensors",
    ] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        // Per-episode steps/s differ between runs; compare the CSV without that column.
        if f.ends_with(".csv") {
            let strip = |v: &[u8]| -> Vec<String> {
                String::from_utf8_lossy(v)
                    .lines()
                    .map(|l| l.rsplit_once(',').unwrap().0.to_string())
                    .collect()
            };
            assert_eq!(strip(&x), strip(&y), "{f} differs");
            assert_eq!(strip(&x).len(), 7, "header + 6 episodes");
        } else if f.starts_with("run/checkpoint") {
            // The checkpoint's metadata holds those CSV rows too: compare the training state.
            let (sa, _) = decode_state(&x).unwrap();
            let (sb, _) = decode_state(&y).unwrap();
            assert_eq!(sa.actor().params(), sb.actor().params());
            assert_eq!(sa.critic_target().params(), sb.critic_target().params());
            assert_eq!(sa.total_steps(), sb.total_steps());
        } else {
            // safetensors writes its metadata map in hash order, so compare the contents.
            let (pa, pb) = (
                DdpgPolicy::from_bytes("a", &x).unwrap(),
                DdpgPolicy::from_bytes("b", &y).unwrap(),
            );
            assert_eq!(
                pa.actor().params(),
                pb.actor().params(),
                "{f}: weights differ"
            );
            assert_eq!(pa.metadata(), pb.metadata(), "{f}: metadata differs");
        }
    }
    // Another seed or another scenario cannot resume this run.
    let mut other = opts(&b, 8, true);
    other.seed = 4;
    assert!(train(small(), &other)
        .unwrap_err()
        .to_string()
        .contains("seed"));
    let mut sc = small();
    sc.r_c = 100.0;
    assert!(train(sc, &opts(&b, 8, true))
        .unwrap_err()
        .to_string()
        .contains("another scenario"));
}

#[test]
fn a_policy_refuses_a_swarm_of_another_size_and_plans_in_bounds() {
    let d = tmp("policy");
    train(small(), &opts(&d, 2, false)).unwrap();
    let bytes = std::fs::read(d.join("policy.safetensors")).unwrap();
    let policy = DdpgPolicy::from_bytes("ddpg", &bytes).unwrap();
    assert_eq!(policy.n(), 4);
    assert_eq!(
        policy.metadata().get("scenario").map(String::as_str),
        Some("small")
    );
    let world = World::new(small());
    let uavs = |n: usize| -> Vec<UavState> {
        (0..n)
            .map(|i| UavState {
                id: format!("u{i}"),
                x: 10.0 + 30.0 * i as f64,
                y: 200.0,
                sensed: None,
                accuracy_m: None,
                holds: false,
            })
            .collect()
    };
    let state = SwarmState::validate(&world, &uavs(5), None).unwrap();
    let e = policy.plan(&world, &state).unwrap_err();
    assert_eq!(e.code, "swarm_size");
    assert!(
        e.message.contains("N = 4") && e.message.contains("lists 5"),
        "{}",
        e.message
    );
    let state = SwarmState::validate(&world, &uavs(4), None).unwrap();
    let plan = policy.plan(&world, &state).unwrap();
    assert_eq!(plan.commands.len(), 4);
    assert_eq!(plan.commands[0].speed, 0.0, "the sink hovers");
    for c in &plan.commands {
        assert!(c.speed.is_finite() && (0.0..=world.scenario.v_max).contains(&c.speed));
        assert!(c.heading.is_finite() && (0.0..std::f64::consts::TAU).contains(&c.heading));
    }
    // Garbage is a clear error, not a panic.
    assert!(DdpgPolicy::from_bytes("x", b"not a policy")
        .unwrap_err()
        .contains("not a skycover policy"));
}

#[test]
fn a_killed_training_run_leaves_a_loadable_checkpoint_and_policy() {
    use std::process::{Command, Stdio};
    let d = tmp("kill");
    let scenario = d.join("small.json");
    std::fs::write(
        &scenario,
        serde_json::to_string(&small().to_file()).unwrap(),
    )
    .unwrap();
    let policy = d.join("p.safetensors");
    let run = d.join("run");
    // Kill the process at staggered moments; after each kill everything present must load, and
    // `--resume` must carry on from it.
    for (k, wait_ms) in [150u64, 400, 700, 1100].iter().enumerate() {
        let mut child = Command::new(env!("CARGO_BIN_EXE_skycover"))
            .args([
                "train",
                scenario.to_str().unwrap(),
                "--episodes",
                "400",
                "--checkpoint-every",
                "1",
                "--seed",
                "5",
            ])
            .args([
                "--out",
                policy.to_str().unwrap(),
                "--run-dir",
                run.to_str().unwrap(),
            ])
            .args(if k > 0 { vec!["--resume"] } else { vec![] })
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(*wait_ms));
        child.kill().unwrap(); // SIGKILL: no chance to clean up
        child.wait().unwrap();
        if let Ok(bytes) = std::fs::read(run.join("checkpoint.safetensors")) {
            let (agent, meta) = decode_state(&bytes).expect("checkpoint decodes after a kill");
            let rows = meta
                .get("train.csv")
                .map(|c| c.lines().count())
                .unwrap_or(0) as u64;
            assert_eq!(rows, agent.episodes());
        }
        if let Ok(bytes) = std::fs::read(&policy) {
            DdpgPolicy::from_bytes("p", &bytes).expect("policy loads after a kill");
        }
        // No temp file is left looking like a real one.
        for e in std::fs::read_dir(&run).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            assert!(
                !name.ends_with(".safetensors") || name == "checkpoint.safetensors",
                "{name}"
            );
        }
    }
}

#[test]
fn python_reads_the_policy_file() {
    // Python's `safetensors` (pip install safetensors numpy) must load the policy as plain arrays.
    if !common::outside_tool(
        common::runs("python3", &["-c", "import safetensors, numpy"]),
        "python3 with safetensors and numpy",
        "`python3 -m pip install safetensors numpy`",
        "reading a policy file from Python",
    ) {
        return;
    }
    let d = tmp("python");
    train(small(), &opts(&d, 1, false)).unwrap();
    let script = r#"
import sys, json
from safetensors import safe_open
from safetensors.numpy import load_file
t = load_file(sys.argv[1])
with safe_open(sys.argv[1], framework="numpy") as f:
    meta = f.metadata()
print(json.dumps({"shapes": {k: list(v.shape) for k, v in t.items()}, "n": meta["n"], "scenario": meta["scenario"]}))
"#;
    let out = std::process::Command::new("python3")
        .args(["-c", script, d.join("policy.safetensors").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["n"], "4");
    assert_eq!(v["scenario"], "small");
    // [out, in] like PyTorch's nn.Linear: 12 -> 16 -> 16 -> 8.
    assert_eq!(v["shapes"]["actor.0.weight"], serde_json::json!([16, 12]));
    assert_eq!(v["shapes"]["actor.2.weight"], serde_json::json!([8, 16]));
    assert_eq!(v["shapes"]["actor.2.bias"], serde_json::json!([8]));
}

#[test]
fn the_preactivation_penalty_pulls_a_saturated_actor_out_of_saturation() {
    use skycover::learn::ddpg::Ddpg;
    // A big output-layer init saturates the tanh from the start (mean |z| about 6 for
    // z = atanh(a)). With zero rewards the critic's gradient carries no signal; the penalty must
    // pull z toward 0 clearly faster than that noise does (measured: 0.26 with it, 1.32 without).
    let run = |penalty: f32| -> (f64, f64) {
        let cfg = DdpgConfig {
            actor_hidden: vec![16],
            critic_hidden: vec![16],
            final_layer_scale: 4.0,
            warmup_steps: 0,
            batch_size: 8,
            actor_lr: 1e-2,
            actor_preact_penalty: penalty,
            seed: 9,
            ..DdpgConfig::default()
        };
        let mut agent = Ddpg::new(cfg, 3, 2).unwrap();
        let obs: Vec<Vec<f32>> = (0..16)
            .map(|i| vec![(i as f32 * 0.37).sin(), (i as f32 * 0.11).cos(), 0.5])
            .collect();
        let mean_z = |agent: &Ddpg| -> f64 {
            let mut s = 0.0;
            for o in &obs {
                for a in agent.act(o) {
                    s += (a.clamp(-0.999999, 0.999999) as f64).atanh().abs();
                }
            }
            s / (2.0 * obs.len() as f64)
        };
        for o in &obs {
            agent.observe(o, &[0.0, 0.0], 0.0, o, true);
        }
        let before = mean_z(&agent);
        for _ in 0..300 {
            agent.update();
        }
        (before, mean_z(&agent))
    };
    let (before, with) = run(1.0);
    let (_, without) = run(0.0);
    assert!(before > 1.0, "the init saturates: mean |z| = {before}");
    eprintln!(
        "mean |z|: {before} at init; after 300 updates {with} with the penalty, {without} without"
    );
    assert!(
        with < 0.5 * without,
        "penalty: mean |z| {before} -> {with}; without {without}"
    );
}

// ---------------------------------------------------------------------------------------------
// Training safety: options on resume, content hashes, identical bytes, defaults, progress.

#[test]
fn resume_refuses_changed_learner_options_by_name() {
    let d = tmp("changed");
    train(small(), &opts(&d, 2, false)).unwrap();
    let mut changed = opts(&d, 4, true);
    changed.ddpg.actor_lr = 1e-3;
    changed.ddpg.warmup_steps = 7;
    let e = train(small(), &changed).unwrap_err().to_string();
    assert!(
        e.contains("--actor-lr is 0.001 but the checkpoint was made with 0.0001"),
        "{e}"
    );
    assert!(
        e.contains("--warmup-steps is 7 but the checkpoint was made with 20"),
        "{e}"
    );
    let mut mode = small();
    mode.reward_mode = skycover::model::reward::RewardMode::Paper;
    let e = train(mode, &opts(&d, 4, true)).unwrap_err().to_string();
    assert!(
        e.contains("--reward-mode is paper but the checkpoint was made with coverage"),
        "{e}"
    );
    // Unchanged options resume.
    train(small(), &opts(&d, 4, true)).unwrap();
}

#[test]
fn a_flipped_byte_in_a_checkpoint_or_policy_is_refused() {
    let d = tmp("flip");
    train(small(), &opts(&d, 2, false)).unwrap();
    for (f, is_state) in [
        ("run/checkpoint.safetensors", true),
        ("policy.safetensors", false),
    ] {
        let good = std::fs::read(d.join(f)).unwrap();
        assert!(skycover::learn::checkpoint::has_content_hash(&good), "{f}");
        // Flip one bit in the tensor data (the last byte) and one in the middle.
        for pos in [good.len() - 1, good.len() / 2] {
            let mut bad = good.clone();
            bad[pos] ^= 0x01;
            let err = if is_state {
                decode_state(&bad).err().map(|e| e.to_string())
            } else {
                DdpgPolicy::from_bytes("p", &bad).err()
            };
            let err = err.unwrap_or_else(|| panic!("{f}: a flipped byte at {pos} loaded"));
            assert!(
                err.contains("hash") || err.contains("safetensors"),
                "{f}: {err}"
            );
        }
    }
    // The bundled policies predate the hash and still load.
    for (stem, bytes) in skycover::planner::ddpg::BUNDLED_POLICIES {
        DdpgPolicy::from_bytes(stem, bytes).unwrap();
    }
}

#[test]
fn identical_training_runs_give_byte_identical_policy_files() {
    let (a, b) = (tmp("same-a"), tmp("same-b"));
    train(small(), &opts(&a, 3, false)).unwrap();
    train(small(), &opts(&b, 3, false)).unwrap();
    let (x, y) = (
        std::fs::read(a.join("policy.safetensors")).unwrap(),
        std::fs::read(b.join("policy.safetensors")).unwrap(),
    );
    assert!(x == y, "same options, different policy bytes");
}

#[test]
fn resume_without_options_reads_them_from_the_checkpoint() {
    let d = tmp("resume-cli");
    std::fs::write(
        d.join("small.json"),
        serde_json::to_string(&small().to_file()).unwrap(),
    )
    .unwrap();
    let base = [
        "train",
        "small.json",
        "--out",
        "p.safetensors",
        "--checkpoint-every",
        "1",
    ];
    let first = [
        &base[..],
        &[
            "--episodes",
            "2",
            "--reward-mode",
            "paper",
            "--actor-lr",
            "0.001",
            "--warmup-steps",
            "10",
            "--seed",
            "4",
        ],
    ]
    .concat();
    let o = cli(&d, &first);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Without repeating a single option.
    let o = cli(&d, &[&base[..], &["--episodes", "3", "--resume"]].concat());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("resuming at episode 3 of 3"), "{err}");
    let meta = DdpgPolicy::from_bytes("p", &std::fs::read(d.join("p.safetensors")).unwrap())
        .unwrap()
        .metadata()
        .clone();
    assert_eq!(meta["reward_mode"], "paper");
    assert_eq!(meta["seed"], "4");
    assert_eq!(meta["episodes"], "3");
    // One option given with another value: refused, naming it.
    let o = cli(
        &d,
        &[
            &base[..],
            &["--episodes", "4", "--resume", "--actor-lr", "0.0001"],
        ]
        .concat(),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("--actor-lr is 0.0001 but the checkpoint was made with 0.001"),
        "{err}"
    );
}

#[test]
fn train_defaults_to_the_coverage_reward_and_says_so() {
    let d = tmp("default-mode");
    let mut sc = small();
    sc.reward_mode = skycover::model::reward::RewardMode::Paper; // the scenario says paper
    std::fs::write(
        d.join("s.json"),
        serde_json::to_string(&sc.to_file()).unwrap(),
    )
    .unwrap();
    let o = cli(
        &d,
        &["train", "s.json", "--episodes", "1", "--warmup-steps", "5"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(d.join("runs/train/small.safetensors")).unwrap();
    let p = DdpgPolicy::from_bytes("p", &bytes).unwrap();
    assert_eq!(p.metadata()["reward_mode"], "coverage");
    let help = String::from_utf8_lossy(&cli(&d, &["train", "--help"]).stdout).into_owned();
    assert!(help.contains("[default: coverage]"), "{help}");
}

#[test]
fn time_left_is_estimated_from_recent_episodes() {
    use skycover::cli::train::{RecentEpisodes, RECENT_EPISODES};
    assert_eq!(RECENT_EPISODES, 10);
    // Five quick warm-up episodes, then slow learning ones: 10 left at the recent pace.
    let mut recent = RecentEpisodes::default();
    assert_eq!(recent.time_left(10), 0.0);
    for t in [0.1, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0, 1.0, 1.0] {
        recent.push(t);
    }
    assert!((recent.time_left(10) - 5.5).abs() < 1e-9);
    // Five more slow ones push the warm-up episodes out of the window.
    for _ in 0..5 {
        recent.push(1.0);
    }
    assert!((recent.time_left(10) - 10.0).abs() < 1e-9);
    assert_eq!(recent.time_left(0), 0.0);
}
