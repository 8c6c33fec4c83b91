//! What the support-contact termination (SPEC §5: > 25 N on the table) sees when the open hand
//! keeps descending past the scripted grasp height: the table's force step by step, and what
//! presses on it — straight fingers meeting the table beside a small target, or a tall target
//! pushed down into it. A diagnostic (ignored; `cargo test -p promptpick-actors --release --lib
//! table_press -- --ignored --nocapture`; results in docs/runs/README.md, `t1-lenient-s15`), with
//! one assertion: pressing past the grasp height exceeds the termination's 25 N somewhere.
use std::sync::Arc;

use nalgebra::{UnitQuaternion, Vector6};

use super::config::SimConfig;
use super::shard::{Shard, StepOutput};
use super::world::Role;
use super::{ACTION_DIM, kinematics, scripted};

/// Descent speed past the grasp height, m/s (the script descends at up to 0.35).
const PRESS_SPEED: f32 = 0.05;
const PRESS_STEPS: usize = 12;

#[test]
#[ignore = "diagnostic: prints the table force of an open hand pressed down past the grasp height"]
fn table_press_force_of_the_open_hand_descending_past_the_grasp_height() {
    // No support-contact termination, so that each press runs its course and shows its forces.
    let spec_limit = super::config::RewardWeights::default().table_force_limit;
    let cfg = SimConfig {
        rewards: super::config::RewardWeights { table_force_limit: f32::INFINITY, ..Default::default() },
        ..SimConfig::default()
    };
    let objects = Arc::new(crate::objects::load_builtin());
    let mut presses_over_the_limit = 0;
    for seed in 0..12u64 {
        let mut s = match Shard::new(&cfg, objects.clone(), 1, 500 + seed) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
        let mut ctrl = scripted::ScriptedGrasp::default();
        let mut a = [0.0f32; ACTION_DIM];
        let mut out = StepOutput::default();
        let name = s.object_names(0)[s.target_object(0)].to_owned();
        // The script up to the end of its descent (the hand open around the target).
        let mut ended = None;
        for _ in 0..80 {
            let p = s.privileged(0);
            ctrl.act(&p, &cfg, &mut a);
            if ctrl.phase_name() == "close" {
                break;
            }
            s.step(&a, &mut out);
            if let Some(f) = out.finished.first() {
                ended = Some(f.end);
                break;
            }
        }
        if let Some(end) = ended {
            println!("{name:28} ended before the press: {end:?}");
            continue;
        }
        println!("{name:28} press at {PRESS_SPEED} m/s, hand open:");
        let mut peak = 0.0f32;
        for k in 0..PRESS_STEPS {
            let p = s.privileged(0);
            let frames = kinematics::forward(&p.q);
            let q_err = UnitQuaternion::from_rotation_matrix(&ctrl.hand_rotation()) * p.flange.rotation.inverse();
            let w = q_err.scaled_axis() * scripted::KR;
            let qd = kinematics::resolved_rate(
                &frames,
                &p.grasp_point,
                &Vector6::new(0.0, 0.0, -PRESS_SPEED, w.x, w.y, w.z),
                0.02,
            );
            scripted::arm_actions_for(&cfg, &p.vel_target, &qd, &mut a);
            // Fingers straight (servo action −1); the thumb keeps the opposition the script chose.
            for v in a.iter_mut().skip(7) {
                *v = -1.0;
            }
            s.step(&a, &mut out);
            let tip_floor = p.fingertips.iter().map(|t| t.z - p.support_height).fold(f32::INFINITY, f32::min);
            let c = s.env(0).last_contacts;
            let partner = match c.table_partner {
                Some((Role::Finger, i)) => format!("finger {}", super::hand::JOINTS.get(i).map_or("?", |j| j.name)),
                Some((role, _)) => format!("{role:?}"),
                None => "-".into(),
            };
            peak = peak.max(c.table_force);
            let end = out.finished.first().map(|f| f.end);
            println!(
                "  step {k:2}  lowest tip {:6.1} mm above the table before the step  table force {:9.1} N  from {partner:18}  palm in {}  {}",
                tip_floor * 1000.0,
                c.table_force,
                c.palm_penetrates,
                end.map_or(String::new(), |e| format!("{e:?}"))
            );
            if end.is_some() {
                break;
            }
        }
        presses_over_the_limit += usize::from(peak > spec_limit);
    }
    assert!(presses_over_the_limit > 0, "no press past the grasp height put more than {spec_limit} N on the table");
}
