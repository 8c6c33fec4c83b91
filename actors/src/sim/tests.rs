//! Behaviour tests of the whole simulation on real rapier physics: determinism, reward terms on
//! hand-built situations, contact terminations, the NaN guard, the hand's closing direction and the
//! bin walls' contacts.

use std::sync::Arc;

use rapier3d::glamx::Vec3;
use rapier3d::math::Pose;
use rapier3d::prelude::RigidBodyType;

use super::test_objects::representative;
use super::*;
use super::{hand, world};

fn cfg_with(object: &str) -> SimConfig {
    SimConfig { object_filter: Some(object.into()), ..SimConfig::default() }
}

fn shard(cfg: &SimConfig, envs: usize, seed: u64) -> Shard {
    match Shard::new(cfg, Arc::new(representative()), envs, seed) {
        Ok(s) => s,
        Err(e) => panic!("shard: {e}"),
    }
}

/// The contact knobs of the diagnostic runs below: `PREDICTION` (metres) and `RECYCLE_WALLS` (set:
/// the bin walls' contacts are recycled like all others).
fn contact_knobs_from_env(cfg: &mut SimConfig) {
    set_from_env("PREDICTION", &mut cfg.solver.prediction_distance);
    cfg.solver.fresh_wall_contacts &= std::env::var("RECYCLE_WALLS").is_err();
}

fn actions(n: usize, t: usize) -> Vec<f32> {
    // A deterministic, varied action sequence without an RNG.
    (0..n * ACTION_DIM).map(|i| (((i * 37 + t * 101) % 200) as f32 / 100.0 - 1.0) * 0.3).collect()
}

#[test]
fn solver_contact_distances_from_the_config_reach_rapier() {
    let mut cfg = cfg_with("soup_can");
    cfg.solver.prediction_distance = 0.004;
    cfg.solver.allowed_linear_error = 0.001;
    let mut s = shard(&cfg, 1, 3);
    let mut out = StepOutput::default();
    for t in 0..5 {
        s.step(&actions(1, t), &mut out);
    }
    let p = &s.env(0).world.integration_parameters;
    assert_eq!(p.normalized_prediction_distance, 0.004);
    assert_eq!(p.normalized_allowed_linear_error, 0.001);
}

#[test]
fn same_seed_and_config_give_bit_identical_observations() {
    let cfg = SimConfig { objects_per_env: 3, ..SimConfig::default() };
    let run = || {
        let mut s = shard(&cfg, 2, 7);
        let mut out = StepOutput::default();
        let mut obs = vec![0.0f32; 2 * TEACHER_OBS_DIM];
        let mut trace = Vec::new();
        for t in 0..25 {
            s.step(&actions(2, t), &mut out);
            s.teacher_obs(&mut obs);
            trace.extend(obs.iter().map(|x| x.to_bits()));
        }
        trace
    };
    let a = run();
    let b = run();
    assert_eq!(a, b);
    let other = shard(&cfg, 2, 8);
    let mut o1 = vec![0.0f32; 2 * TEACHER_OBS_DIM];
    other.teacher_obs(&mut o1);
    assert_ne!(
        o1.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        a[..2 * TEACHER_OBS_DIM].to_vec(),
        "another seed differs"
    );
}

#[test]
fn observations_are_finite_and_student_is_the_teacher_prefix() {
    let cfg = SimConfig { objects_per_env: 2, ..SimConfig::default() };
    let mut s = shard(&cfg, 2, 3);
    let mut out = StepOutput::default();
    s.step(&actions(2, 0), &mut out);
    let mut t = vec![0.0f32; 2 * TEACHER_OBS_DIM];
    let mut p = vec![0.0f32; 2 * STUDENT_PROPRIO_DIM];
    s.teacher_obs(&mut t);
    s.student_proprio(&mut p);
    assert!(t.iter().all(|x| x.is_finite()));
    for e in 0..2 {
        assert_eq!(
            &t[e * TEACHER_OBS_DIM..e * TEACHER_OBS_DIM + STUDENT_PROPRIO_DIM],
            &p[e * STUDENT_PROPRIO_DIM..(e + 1) * STUDENT_PROPRIO_DIM]
        );
    }
    // Target-to-goal equals goal minus the OBB centre (mean of the corners).
    let c: Vec<f32> =
        (0..3).map(|d| (0..8).map(|i| t[obs::TARGET_CORNERS.offset + 3 * i + d]).sum::<f32>() / 8.0).collect();
    for d in 0..3 {
        let g = t[obs::GOAL.offset + d];
        assert!((t[obs::TARGET_TO_GOAL.offset + d] - (g - c[d])).abs() < 1e-4);
    }
}

#[test]
fn resting_object_presses_on_the_table_with_its_weight() {
    let cfg = cfg_with("soup_can");
    let mut s = shard(&cfg, 1, 1);
    let mut out = StepOutput::default();
    let idle = [0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, -1.0, -1.0, -1.0, -1.0];
    for _ in 0..3 {
        s.step(&idle, &mut out);
    }
    let f = s.env(0).last_contacts.table_force;
    let w = 0.349 * 9.81;
    assert!((f - w).abs() < 0.35 * w, "table force {f} N vs weight {w} N");
}

#[test]
fn lift_reward_of_a_hand_raised_object_equals_the_formula() {
    let cfg = cfg_with("soup_can");
    let mut s = shard(&cfg, 1, 2);
    let env = s.env_mut(0);
    let body = env.objects[env.target].body;
    let h = 0.05;
    let Some(b) = env.world.bodies.get_mut(body) else { panic!("target body") };
    let p = *b.position();
    b.set_body_type(RigidBodyType::KinematicPositionBased, true);
    b.set_position(Pose::from_parts(p.translation + Vec3::new(0.0, 0.0, h), p.rotation), true);
    b.set_next_kinematic_position(Pose::from_parts(p.translation + Vec3::new(0.0, 0.0, h), p.rotation));
    let mut out = StepOutput::default();
    s.step(&[0.0; ACTION_DIM], &mut out);
    let lift = s.env(0).episode.terms.lift;
    let expect = cfg.rewards.lift * h;
    assert!((lift - expect).abs() < 0.05 * expect, "lift term {lift} vs {expect}");
    assert!(!s.env(0).episode.lifted, "5 cm is below h_lifted");
}

#[test]
fn arm_pushed_into_the_table_terminates_the_episode() {
    let cfg = cfg_with("tennis_ball");
    let mut s = shard(&cfg, 1, 4);
    // Shoulder tilted below horizontal: upper arm and forearm pass through the table top.
    s.env_mut(0).robot.q = [std::f32::consts::PI, 0.5, 0.0, -1.57, -1.57, 0.0];
    let mut out = StepOutput::default();
    s.step(&[0.0; ACTION_DIM], &mut out);
    assert!(out.terminated[0], "terminated");
    assert_eq!(out.finished.len(), 1);
    assert_eq!(out.finished[0].end, EpisodeEnd::ArmContact);
    assert!(!out.truncated[0]);
}

#[test]
fn non_finite_state_resets_the_env_and_counts_it() {
    let cfg = cfg_with("soup_can");
    let mut s = shard(&cfg, 1, 5);
    let env = s.env_mut(0);
    let body = env.objects[0].body;
    if let Some(b) = env.world.bodies.get_mut(body) {
        b.set_linvel(Vec3::new(f32::NAN, 0.0, 0.0), true);
    }
    let mut out = StepOutput::default();
    s.step(&[0.0; ACTION_DIM], &mut out);
    assert_eq!(s.nan_resets(), 1);
    assert!(out.truncated[0]);
    let mut t = vec![0.0f32; TEACHER_OBS_DIM];
    s.teacher_obs(&mut t);
    assert!(t.iter().all(|x| x.is_finite()));
}

#[test]
fn closing_servos_curl_fingers_towards_the_thumb() {
    let cfg = cfg_with("tennis_ball");
    let mut s = shard(&cfg, 1, 6);
    let tip_y = |s: &Shard| {
        let env = s.env(0);
        let palm = env.robot.palm_pose(&env.world.bodies);
        palm.inverse_transform_point(env.robot.tip_pose(&env.world.bodies, 1).translation).y
    };
    let before = tip_y(&s);
    let mut out = StepOutput::default();
    let close = [0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0];
    for _ in 0..8 {
        s.step(&close, &mut out);
    }
    let after = tip_y(&s);
    assert!(after > before + 0.04, "index tip y in hand frame {before} → {after}");
}

/// The feasibility check on the in-code objects; slow in debug builds, run with
/// `cargo test -p promptpick-actors --release --lib scripted_grasp -- --ignored --nocapture`.
#[test]
#[ignore]
fn scripted_grasp_lifts_representative_objects() {
    let eps: usize = std::env::var("SCRIPTED_EPISODES").ok().and_then(|v| v.parse().ok()).unwrap_or(5);
    for (scene, n) in [(SceneKind::Tabletop, 1), (SceneKind::Bin, 3)] {
        let cfg = SimConfig { scene, objects_per_env: n, ..SimConfig::default() };
        let r = match scripted::run_scripted(&cfg, Arc::new(representative()), eps, 11) {
            Ok(r) => r,
            Err(e) => panic!("{e}"),
        };
        println!("{scene:?} x{n}: lifted {:.3} goal {:.3} ends {:?}", r.lifted_rate, r.goal_rate, r.ends);
        for o in &r.per_object {
            println!("  {:16} {}/{} lifted, {} goal", o.name, o.lifted, o.episodes, o.goal);
        }
    }
}

/// Step-by-step trace of one scripted episode, for tuning:
/// `TRACE_OBJECT=soup_can cargo test -p promptpick-actors --release --lib trace_scripted -- --ignored --nocapture`.
#[test]
#[ignore]
fn trace_scripted_episode() {
    let name = std::env::var("TRACE_OBJECT").unwrap_or_else(|_| "soup_can".into());
    let mut cfg = SimConfig { object_filter: Some(name), ..SimConfig::default() };
    if std::env::var("TRACE_SCENE").is_ok_and(|v| v == "bin") {
        cfg.scene = SceneKind::Bin;
        cfg.objects_per_env = 3;
    }
    set_from_env("TRACE_OBJECTS", &mut cfg.objects_per_env);
    contact_knobs_from_env(&mut cfg);
    let seed = std::env::var("TRACE_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(11);
    let mut s = if name_is_builtin(&cfg) {
        match Shard::new(&cfg, Arc::new(crate::objects::load_builtin()), 1, seed) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        }
    } else {
        shard(&cfg, 1, seed)
    };
    let mut ctrl = scripted::ScriptedGrasp::default();
    let mut a = [0.0f32; ACTION_DIM];
    let mut out = StepOutput::default();
    for t in 0..100 {
        let p = s.privileged(0);
        ctrl.act(&p, &cfg, &mut a);
        s.step(&a, &mut out);
        let env = s.env(0);
        let c = env.last_contacts;
        let maxv = env.world.bodies.iter().map(|(_, b)| b.linvel().length()).fold(0.0f32, f32::max);
        println!(
            "t{t:3} {:?} g=({:.3},{:.3},{:.3}) obj=({:.3},{:.3},{:.3}) arm={:.1}N table={:.1}N pen={}/{} maxv={maxv:.2} q={:?}",
            ctrl.phase_name(),
            p.grasp_point.x,
            p.grasp_point.y,
            p.grasp_point.z,
            p.target_center.x,
            p.target_center.y,
            p.target_center.z,
            c.arm_force,
            c.table_force,
            c.arm_penetrates,
            c.palm_penetrates,
            p.q
        );
        let palm = env.robot.palm_pose(&env.world.bodies);
        let tips: Vec<String> = (0..5)
            .map(|k| {
                let l = palm.inverse_transform_point(env.robot.tip_pose(&env.world.bodies, k).translation);
                format!("({:.3},{:.3})", l.y, l.z)
            })
            .collect();
        let o = palm.inverse_transform_point(rapier3d::glamx::Vec3::new(
            p.target_center.x,
            p.target_center.y,
            p.target_center.z,
        ));
        for pair in env.world.narrow_phase.contact_pairs() {
            let f = pair.total_impulse_magnitude() / env.world.integration_parameters.dt;
            if f > 2.0 {
                let r = |h| env.world.colliders.get(h).and_then(|c| world::role_of(c.user_data));
                println!("     pair {:?} {:?} {f:.1}N", r(pair.collider1), r(pair.collider2));
                if let Some(c1) = env.world.colliders.get(pair.collider1) {
                    for m in pair.manifolds() {
                        for pt in &m.points {
                            let w = c1.position() * pt.local_p1;
                            println!(
                                "       at ({:.3},{:.3},{:.3}) dist {:.4} impulse {:.3} normal {:?}",
                                w.x, w.y, w.z, pt.dist, pt.data.impulse, m.data.normal
                            );
                        }
                    }
                }
            }
        }
        println!(
            "     thumb sp {:?} servo {:?} pos {:?} gaps {:?}",
            &env.robot.joint_setpoints[..3],
            &env.robot.servo_target[..2],
            env.robot.servo_position,
            env.robot.finger_gaps.map(|g| (g * 1000.0).round() as i32)
        );
        println!("     tips(y,z)_H {} obj_H ({:.3},{:.3},{:.3})", tips.join(" "), o.x, o.y, o.z);
        if cfg.scene == SceneKind::Bin {
            let gaps: Vec<String> = p
                .fingertips
                .iter()
                .map(|t| format!("{:.3}@{:.3}", world::bin_wall_gap(t.x, t.y), t.z - p.support_height))
                .collect();
            println!("     tips wall gap@height {}", gaps.join(" "));
        }
        if let Some(f) = out.finished.first() {
            println!("end {:?} lifted {} goal {} terms {:?}", f.end, f.lifted, f.goal, f.terms);
            break;
        }
    }
}

#[test]
#[ignore]
fn trace_free_hand_closing() {
    let cfg = cfg_with("tennis_ball");
    let mut s = shard(&cfg, 1, 6);
    let mut out = StepOutput::default();
    let close = [0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0];
    for t in 0..12 {
        s.step(&close, &mut out);
        let env = s.env(0);
        let palm = env.robot.palm_pose(&env.world.bodies);
        let tips: Vec<String> = (0..5)
            .map(|k| {
                let l = palm.inverse_transform_point(env.robot.tip_pose(&env.world.bodies, k).translation);
                format!("({:.3},{:.3},{:.3})", l.x, l.y, l.z)
            })
            .collect();
        println!("t{t} {} sp={:?}", tips.join(" "), &env.robot.joint_setpoints[..3]);
    }
}

/// The feasibility check of issue 2 on the built-in 60-object set:
/// `cargo test -p promptpick-actors --release --lib scripted_builtin -- --ignored --nocapture`.
#[test]
#[ignore]
fn scripted_builtin_all_training_objects() {
    let eps: usize = std::env::var("SCRIPTED_EPISODES").ok().and_then(|v| v.parse().ok()).unwrap_or(4);
    let set = Arc::new(crate::objects::load_builtin());
    let only = std::env::var("SCRIPTED_SCENE").unwrap_or_default();
    for (scene, n) in [(SceneKind::Tabletop, 1), (SceneKind::Bin, 3)] {
        if !only.is_empty() && !format!("{scene:?}").eq_ignore_ascii_case(&only) {
            continue;
        }
        let mut cfg = SimConfig { scene, objects_per_env: n, ..SimConfig::default() };
        // Knobs of the feasibility sweeps in docs/simulation.md (unset: the defaults).
        set_from_env("SCRIPTED_OBJECTS", &mut cfg.objects_per_env);
        set_from_env("SUBSTEPS", &mut cfg.solver.substeps);
        contact_knobs_from_env(&mut cfg);
        set_from_env("SLOP", &mut cfg.solver.allowed_linear_error);
        set_from_env("FRICTION", &mut cfg.hand.friction);
        set_from_env("CONTACT_HZ", &mut cfg.solver.contact_frequency);
        set_from_env("LINK_MASS", &mut cfg.hand.link_mass);
        set_from_env("MAX_TORQUE", &mut cfg.hand.max_torque);
        set_from_env("THUMB_STIFF", &mut cfg.hand.thumb_stiffness_scale);
        set_from_env("THUMB_TORQUE", &mut cfg.hand.thumb_torque_scale);
        set_from_env("STIFFNESS", &mut cfg.hand.stiffness);
        set_from_env("EXTRA_ITERS", &mut cfg.solver.finger_extra_iterations);
        set_from_env("ARMATURE", &mut cfg.hand.armature);
        set_from_env("SQUEEZE", &mut cfg.hand.squeeze_depth);
        set_from_env("STOP_FORCE", &mut cfg.hand.stop_force);
        set_from_env("CREEP_SPEED", &mut cfg.hand.creep_speed);
        if std::env::var("KINEMATIC_HAND").is_ok() {
            cfg.hand.model = crate::sim::HandModel::Kinematic;
        }
        cfg.solver.contact_recycling &= std::env::var("NO_RECYCLE").is_err();
        cfg.solver.coulomb_friction |= std::env::var("COULOMB").is_ok();
        cfg.solver.warmstart_joints |= std::env::var("WARM_JOINTS").is_ok();
        let t = std::time::Instant::now();
        let mut seed = 2024u64;
        set_from_env("SCRIPTED_SEED", &mut seed);
        let r = match scripted::run_scripted(&cfg, set.clone(), eps, seed) {
            Ok(r) => r,
            Err(e) => panic!("{e}"),
        };
        println!(
            "{scene:?} x{n}: lifted_rate {:.3} goal_rate {:.3} episodes {} ends {:?} ({:.1}s)",
            r.lifted_rate,
            r.goal_rate,
            r.episodes,
            r.ends,
            t.elapsed().as_secs_f32()
        );
        for o in &r.per_object {
            println!("  {:28} {}/{} lifted, {} goal", o.name, o.lifted, o.episodes, o.goal);
        }
    }
}

/// Overwrites `field` with the environment variable `name` when it is set and parses.
fn set_from_env<T: std::str::FromStr>(name: &str, field: &mut T) {
    if let Some(v) = std::env::var(name).ok().and_then(|v| v.parse().ok()) {
        *field = v;
    }
}

/// `cargo test -p promptpick-actors --release --lib bench_tabletop -- --ignored --nocapture`
#[test]
#[ignore]
fn bench_tabletop_five_objects() {
    let set = Arc::new(crate::objects::load_builtin());
    let mut cfg = SimConfig { objects_per_env: 5, ..SimConfig::default() };
    set_from_env("PHYSICS_HZ", &mut cfg.physics_hz);
    set_from_env("SUBSTEPS", &mut cfg.solver.substeps);
    for (envs, obs) in [(16, bench::BenchObs::Teacher), (16, bench::BenchObs::Student)] {
        match bench::run_bench(&cfg, set.clone(), envs, 5.0, obs) {
            Ok(r) => println!("{obs:?}: {}", serde_json::to_string(&r).unwrap_or_default()),
            Err(e) => panic!("{e}"),
        }
    }
}

fn name_is_builtin(cfg: &SimConfig) -> bool {
    cfg.object_filter.as_deref().is_some_and(|n| crate::objects::load_builtin().by_name(n).is_some())
}

#[test]
fn scene_geometry_lists_every_robot_link_and_object_part() {
    let cfg = SimConfig { scene: SceneKind::Bin, objects_per_env: 2, ..SimConfig::default() };
    let s = shard(&cfg, 1, 9);
    let mut g = crate::geometry::SceneGeometry::default();
    s.scene_geometry(0, &mut g);
    let robot = g.shapes.iter().filter(|p| p.instance == crate::geometry::INSTANCE_ROBOT).count();
    assert_eq!(robot, 1 + 6 + 1 + hand::NUM_FINGER_JOINTS, "base, arm links, palm, finger links");
    let scenery = g.shapes.iter().filter(|p| p.instance == crate::geometry::INSTANCE_SCENERY).count();
    assert_eq!(scenery, 5, "bin floor and four walls");
    let target = crate::geometry::instance_of_object(s.target_object(0));
    assert!(g.shapes.iter().any(|p| p.instance == target));
    assert!(g.shapes.iter().all(|p| p.pose.translation.vector.iter().all(|x| x.is_finite())));
}

/// Where the scripted grasp's bin episodes end by a support contact: the script's phase at that
/// step and the colliders of the strongest pair touching the table or bin (the target, another
/// object, a finger or the palm), for tuning the grasp:
/// `CENSUS_EPISODES=2 cargo test -p promptpick-actors --release --lib support_contact_census -- --ignored --nocapture`.
#[test]
#[ignore]
fn support_contact_census() {
    use std::collections::BTreeMap;
    let episodes: u64 = std::env::var("CENSUS_EPISODES").ok().and_then(|v| v.parse().ok()).unwrap_or(2);
    let objects = Arc::new(crate::objects::load_builtin());
    let names: Vec<String> = objects.split(crate::objects::Split::Train).iter().map(|o| o.name.clone()).collect();
    let mut tally: BTreeMap<(String, String), u32> = BTreeMap::new();
    let mut ends = [0u32; 4];
    for name in &names {
        let cfg = SimConfig {
            object_filter: Some(name.clone()),
            scene: SceneKind::Bin,
            objects_per_env: 3,
            ..SimConfig::default()
        };
        let mut cfg = cfg;
        contact_knobs_from_env(&mut cfg);
        for seed in 0..episodes {
            let mut s = match Shard::new(&cfg, objects.clone(), 1, 1000 + seed) {
                Ok(s) => s,
                Err(e) => panic!("{e}"),
            };
            let mut ctrl = scripted::ScriptedGrasp::default();
            let mut a = [0.0f32; ACTION_DIM];
            let mut out = StepOutput::default();
            for _ in 0..200 {
                let p = s.privileged(0);
                ctrl.act(&p, &cfg, &mut a);
                let phase = ctrl.phase_name();
                let retries = ctrl.retries();
                let target = s.target_object(0);
                s.step(&a, &mut out);
                let Some(f) = out.finished.first() else { continue };
                ends[match f.end {
                    EpisodeEnd::TimeOut => 0,
                    EpisodeEnd::ArmContact => 1,
                    EpisodeEnd::TableContact => 2,
                    EpisodeEnd::Unstable => 3,
                }] += 1;
                if f.end == EpisodeEnd::TableContact {
                    // The env keeps the contact report of the step that ended the episode.
                    let c = s.env(0).last_contacts;
                    let what = match (c.palm_penetrates, c.table_partner) {
                        (true, _) => "palm pushed in".to_owned(),
                        (false, Some((world::Role::Object, i))) if i == target => "the target".to_owned(),
                        (false, Some((world::Role::Object, _))) => "another object".to_owned(),
                        (false, Some((world::Role::Finger, i))) if std::env::var("CENSUS_LINKS").is_ok() => {
                            format!("Finger {}", crate::sim::hand::JOINTS.get(i).map_or("?", |j| j.name))
                        }
                        (false, Some((role, _))) => format!("{role:?}"),
                        (false, None) => "none".to_owned(),
                    };
                    if !f.lifted && (what.starts_with("Finger") || std::env::var("CENSUS_ALL").is_ok()) {
                        // Where the hand was on the step before: which support part a finger reached.
                        let wall_gap = |v: &nalgebra::Vector3<f32>| world::bin_wall_gap(v.x, v.y);
                        let tip_floor =
                            p.fingertips.iter().map(|t| t.z - p.support_height).fold(f32::INFINITY, f32::min);
                        let tip_wall = p.fingertips.iter().map(wall_gap).fold(f32::INFINITY, f32::min);
                        let top = p.target_corners.iter().map(|c| c.z).fold(f32::NEG_INFINITY, f32::max);
                        println!(
                            "{phase:8} {name:24} {what:16} retry {retries} tip above floor {tip_floor:.3}  tip to wall \
                             {tip_wall:.3}  target top {:.3}  target to wall {:.3}",
                            top - p.support_height,
                            wall_gap(&p.target_center)
                        );
                    }
                    *tally
                        .entry((phase.to_owned(), if f.lifted { format!("{what} (after a lift)") } else { what }))
                        .or_default() += 1;
                }
                if f.end == EpisodeEnd::TimeOut && !f.lifted {
                    // Ran out of time without a lift: which phase it was stuck in, and where.
                    let top = p.target_corners.iter().map(|c| c.z).fold(f32::NEG_INFINITY, f32::max);
                    let grasp_to_target = (p.grasp_point - p.target_center).norm();
                    println!(
                        "time-out {phase:8} {name:24} retry {retries} target top {:.3}  target to wall {:.3}  grasp point to target {grasp_to_target:.3}",
                        top - p.support_height,
                        world::bin_wall_gap(p.target_center.x, p.target_center.y)
                    );
                    *tally.entry((phase.to_owned(), "time-out, not lifted".to_owned())).or_default() += 1;
                }
                break;
            }
        }
    }
    println!("ends (time-out, arm, support, unstable): {ends:?}");
    for ((phase, what), n) in &tally {
        println!("{n:4}  {phase:8}  {what}");
    }
}

/// A ball the size of a fingertip moving straight down at the scripted descent's speed, 6 mm inside
/// the +x wall's inner plane, from 5 cm above the wall's top to 6 cm below it: the largest sideways
/// speed any contact gave it (metres per second).
fn sideways_push_passing_a_wall(fresh_wall_contacts: bool) -> f32 {
    use rapier3d::prelude::{ColliderBuilder, PhysicsWorld, RigidBodyBuilder};
    let mut w = PhysicsWorld::new();
    w.gravity = Vec3::ZERO;
    w.integration_parameters.dt = 1.0 / 60.0;
    w.integration_parameters.num_solver_iterations = 4;
    w.integration_parameters.normalized_prediction_distance = 0.02;
    w.integration_parameters.contact_recycling = true;
    world::insert_scenery(&mut w, config::SceneKind::Bin, fresh_wall_contacts);
    let inner_x = world::BIN_CENTER[0] + world::BIN_INNER_HALF[0];
    let rim = world::BIN_FLOOR + world::BIN_WALL_HEIGHT;
    let start = Vec3::new(inner_x - hand::FINGER_RADIUS - 0.006, world::BIN_CENTER[1], rim + 0.05);
    let ball = w.insert_body(RigidBodyBuilder::dynamic().translation(start).linvel(Vec3::new(0.0, 0.0, -0.35)));
    w.insert_collider(ColliderBuilder::ball(hand::FINGER_RADIUS).density(1000.0), Some(ball));
    let mut push = 0.0f32;
    for _ in 0..steps_past_the_rim() {
        w.step();
        if let Some(b) = w.bodies.get(ball) {
            push = push.max(b.linvel().x.abs().max(b.linvel().y.abs()));
        }
    }
    push
}

/// Steps for the ball to go from 5 cm above the rim to 6 cm below it at 0.35 m/s.
fn steps_past_the_rim() -> usize {
    (0.11f32 / 0.35 * 60.0).ceil() as usize
}

#[test]
fn a_finger_passing_inside_a_bin_wall_is_not_pushed_by_it() {
    let push = sideways_push_passing_a_wall(true);
    println!(
        "sideways speed with fresh wall contacts {push:.5} m/s, recycled {:.5}",
        sideways_push_passing_a_wall(false)
    );
    assert!(push < 1e-4, "a wall 6 mm away pushed the ball sideways at {push} m/s");
}
