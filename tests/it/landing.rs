//! Landing on a moving platform: training resumes bit for bit, the bundled policy lands, and
//! `POST /v1/land` answers as documented, with clear errors.

use crate::common;

use common::{conforms, post, post_raw};
use serde_json::{json, Value};
use skycover::cli::land::{paper_landing_config, train_land, LandTrainOptions};
use skycover::learn::checkpoint::decode_state;
use skycover::learn::env::landing::ActionFrame;
use skycover::model::field::Vec2;
use skycover::model::landing::{LandingScenario, Measurement, MeasurementNoise};
use skycover::planner::land::{evaluate, Condition, LandingController, LandingPolicy, PdTracker};
use skycover::server::{app, AppState, ServerConfig};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skycover-land-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn opts(dir: &Path, episodes: u64, resume: bool) -> LandTrainOptions {
    let mut ddpg = paper_landing_config();
    ddpg.warmup_steps = 200;
    LandTrainOptions {
        episodes,
        seed: 3,
        out: dir.join("p.safetensors"),
        run_dir: dir.join("run"),
        checkpoint_every: 1,
        reward_scale: 0.1,
        frame: ActionFrame::Absolute,
        resume,
        progress: false,
        ddpg,
    }
}

fn small() -> LandingScenario {
    // A low start (1 m at 0.5 m/s: about 40 steps an episode) keeps the test fast.
    LandingScenario::from_json(
        r#"{"uav": {"min_start_height": 1, "max_start_height": 1, "descent_speed": 0.5}}"#,
        "small.json",
    )
    .unwrap()
}

#[test]
fn landing_training_resumes_bit_for_bit_and_refuses_other_options() {
    let a = tmp("straight");
    let ra = train_land(small(), &opts(&a, 8, false)).unwrap();
    assert_eq!(ra.episodes, 8);
    let b = tmp("resumed");
    train_land(small(), &opts(&b, 5, false)).unwrap();
    let e = train_land(small(), &opts(&b, 8, false))
        .unwrap_err()
        .to_string();
    assert!(e.contains("--resume"), "{e}");
    train_land(small(), &opts(&b, 8, true)).unwrap();
    // Per-episode steps/s (the last CSV column) differ between runs; the rest must not.
    let strip = |d: &Path| -> Vec<String> {
        std::fs::read_to_string(d.join("run/episodes.csv"))
            .unwrap()
            .lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_string())
            .collect()
    };
    assert_eq!(strip(&a), strip(&b), "episodes.csv differs after resume");
    // safetensors writes its metadata in hash order: compare the contents.
    let read = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
    let (sa, _) = decode_state(&read(&a, "run/checkpoint.safetensors")).unwrap();
    let (sb, _) = decode_state(&read(&b, "run/checkpoint.safetensors")).unwrap();
    assert_eq!(sa.critic_target().params(), sb.critic_target().params());
    assert_eq!(sa.total_steps(), sb.total_steps());
    let pa = LandingPolicy::from_bytes("a", &read(&a, "p.safetensors")).unwrap();
    let pb = LandingPolicy::from_bytes("b", &read(&b, "p.safetensors")).unwrap();
    let m = Measurement {
        position: Vec2::new(0.7, -1.1),
        height: 0.8,
        velocity: Vec2::new(0.2, 0.3),
        contact: 0.0,
        platform_velocity: Vec2::zeros(),
    };
    assert_eq!(pa.action(&m), pb.action(&m), "the resumed policy differs");
    assert_eq!(pa.metadata(), pb.metadata());
    let csv = std::fs::read_to_string(a.join("run/episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9, "header and 8 episodes");
    assert!(std::fs::read_to_string(a.join("run/reward.svg"))
        .unwrap()
        .starts_with("<svg"));
    let mut other = opts(&b, 9, true);
    other.frame = ActionFrame::Platform;
    let e = train_land(small(), &other).unwrap_err().to_string();
    assert!(e.contains("frame absolute (this run: platform)"), "{e}");
    let mut edited = small();
    edited.descent_speed = 0.4;
    let e = train_land(edited, &opts(&b, 9, true))
        .unwrap_err()
        .to_string();
    assert!(e.contains("another scenario"), "{e}");
    // The policy file loads as a landing controller and answers finite references.
    let p =
        LandingPolicy::from_bytes("t", &std::fs::read(a.join("p.safetensors")).unwrap()).unwrap();
    assert_eq!(p.metadata().get("episodes").map(String::as_str), Some("8"));
    assert!((p.descent_speed() - 0.5).abs() < 1e-12);
}

fn condition(name: &str, noise: MeasurementNoise) -> Condition {
    Condition {
        label: name.into(),
        scenario: LandingScenario::bundled(name).unwrap(),
        noise,
        sigma: 0.0,
        units: "physical".into(),
    }
}

#[test]
fn the_bundled_policy_and_the_pd_tracker_land_on_held_out_starts() {
    // 40 trials each (the full 150-trial evaluation is `skycover land-eval`, in the README).
    let policy = LandingPolicy::bundled();
    let pd = PdTracker::default();
    let ctls: [&dyn LandingController; 2] = [&policy, &pd];
    let conds = [
        condition("land-slow", MeasurementNoise::NONE),
        condition("land-fast", MeasurementNoise::NONE),
    ];
    for (s, _) in evaluate(&conds, &ctls, 40, 0) {
        assert!(s.success_rate >= 0.9, "{s:?}");
        assert_eq!(s.timeouts, 0, "{s:?}");
        // Constant descent from 3.5-4.5 m at 0.3 m/s: touchdown 11.7-15 s after the start.
        assert!(s.t_land.mean > 11.6 && s.t_land.mean < 15.1, "{s:?}");
    }
}

fn router() -> axum::Router {
    app(AppState::new(ServerConfig::default()))
}

fn rel(x: f64, y: f64, z: f64, vx: f64, vy: f64) -> Value {
    json!({"x": x, "y": y, "z": z, "vx": vx, "vy": vy})
}

#[tokio::test]
async fn land_route_answers_both_forms_alike_and_pd_by_hand() {
    let app = router();
    // Relative form and absolute form of the same situation give the same answer.
    let a = post(
        &app,
        "/v1/land",
        &json!({"relative": rel(1.0, -0.5, 3.0, 0.2, 0.1), "platform_velocity": {"vx": 0.4, "vy": 0.0}}),
    )
    .await;
    assert_eq!(a.status.as_u16(), 200, "{}", a.text);
    conforms("POST", "/v1/land", &a);
    let b = post(
        &app,
        "/v1/land",
        &json!({"uav": rel(11.0, 19.5, 3.5, 0.6, 0.1), "platform": rel(10.0, 20.0, 0.5, 0.4, 0.0)}),
    )
    .await;
    assert_eq!(b.status.as_u16(), 200, "{}", b.text);
    let (a, b) = (a.json(), b.json());
    for k in ["vx", "vy", "vz"] {
        assert!(
            (a[k].as_f64().unwrap() - b[k].as_f64().unwrap()).abs() < 1e-9,
            "{k}"
        );
    }
    assert_eq!(a["controller"], "ddpg");
    assert_eq!(a["vz"], -0.3);
    assert_eq!(a["touchdown"], false);
    // PD: v = v_p - 1.2 p - 0.2 v_rel = (0.4 - 1.2 - 0.04, 0 + 0.6 - 0.02) = (-0.84, 0.58).
    let r = post(
        &app,
        "/v1/land",
        &json!({"controller": "pd", "relative": rel(1.0, -0.5, 3.0, 0.2, 0.1),
                "platform_velocity": {"vx": 0.4, "vy": 0.0}}),
    )
    .await
    .json();
    assert!((r["vx"].as_f64().unwrap() + 0.84).abs() < 1e-12, "{r}");
    assert!((r["vy"].as_f64().unwrap() - 0.58).abs() < 1e-12, "{r}");
    // Far away the reference is capped at the UAV's 3 m/s.
    let r = post(
        &app,
        "/v1/land",
        &json!({"controller": "pd", "relative": rel(-90.0, 0.0, 3.0, 0.0, 0.0),
                "platform_velocity": {"vx": 0.0, "vy": 0.0}}),
    )
    .await
    .json();
    assert!((r["vx"].as_f64().unwrap() - 3.0).abs() < 1e-12, "{r}");
    // The policy steers toward the platform: east of it, the reference points west.
    let still = json!({"vx": 0.0, "vy": 0.0});
    let r = post(
        &app,
        "/v1/land",
        &json!({"relative": rel(2.0, 0.0, 3.0, 0.0, 0.0), "platform_velocity": still}),
    )
    .await
    .json();
    assert!(r["vx"].as_f64().unwrap() < 0.0, "{r}");
    // The bundled policy feeds the platform's velocity forward, so it needs it.
    let r = post(
        &app,
        "/v1/land",
        &json!({"relative": rel(2.0, 0.0, 3.0, 0.0, 0.0)}),
    )
    .await;
    assert_eq!(r.status.as_u16(), 422, "{}", r.text);
    assert_eq!(r.json()["error"]["field"], "platform_velocity");
    let r = post(
        &app,
        "/v1/land",
        &json!({"relative": rel(0.0, 0.0, 0.0, 0.0, 0.0), "contact": true, "platform_velocity": still}),
    )
    .await
    .json();
    assert_eq!(r["touchdown"], true);
}

#[tokio::test]
async fn land_route_errors_say_what_was_wrong() {
    let app = router();
    for (body, field, needle) in [
        (json!({}), "relative", "missing"),
        (
            json!({"uav": rel(0.0, 0.0, 1.0, 0.0, 0.0)}),
            "platform",
            "needs platform",
        ),
        (
            json!({"relative": rel(0.0, 0.0, 1.0, 0.0, 0.0), "uav": rel(0.0, 0.0, 1.0, 0.0, 0.0)}),
            "relative",
            "not both",
        ),
        (
            json!({"relative": rel(0.0, 1e9, 1.0, 0.0, 0.0)}),
            "relative.y",
            "finite",
        ),
        (
            json!({"controller": "pd", "relative": rel(0.0, 0.0, 1.0, 0.0, 0.0)}),
            "platform_velocity",
            "feeds the platform's velocity forward",
        ),
        (
            json!({"controller": "lqr", "relative": rel(0.0, 0.0, 1.0, 0.0, 0.0)}),
            "controller",
            "known controllers: ddpg, pd",
        ),
        (
            json!({"relative": {"x": 0, "y": 0, "z": 1, "vx": 0}}),
            "relative",
            "vy",
        ),
        (
            json!({"relative": rel(0.0, 0.0, 1.0, 0.0, 0.0), "wind": 3}),
            "",
            "wind",
        ),
    ] {
        let r = post(&app, "/v1/land", &body).await;
        assert_eq!(r.status.as_u16(), 422, "{body}: {}", r.text);
        conforms("POST", "/v1/land", &r);
        let e = &r.json()["error"];
        assert!(
            e["message"].as_str().unwrap().contains(needle),
            "{body}: {e}"
        );
        if !field.is_empty() {
            assert!(
                e["field"].as_str().unwrap_or("").starts_with(field),
                "{body}: {e}"
            );
        }
    }
    let r = post_raw(&app, "/v1/land", r#"{"relative": {"x": 1e400}}"#).await;
    assert_eq!(r.status.as_u16(), 400, "{}", r.text);
    conforms("POST", "/v1/land", &r);
}
