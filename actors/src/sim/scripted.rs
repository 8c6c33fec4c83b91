//! Scripted privileged grasp, the physics feasibility check of SPEC §8: from the privileged state
//! it steers the hand's grasp point above the target, descends, closes the hand, lifts and carries
//! the target to the goal, with resolved-rate inverse kinematics producing joint-velocity actions.
//! `run_scripted` runs every object of a split alone (or with clutter) and reports success rates.

use std::sync::Arc;

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::config::SimConfig;
use super::hand::{self, NUM_SERVOS};
use super::hand_clearance::{
    FootprintPoint, Outline, clutter_clearance, open_hand_footprint, thumb_opposition_for, tilted_down_rotation,
    wall_clearance, with_thumb_swung,
};
use super::kinematics;
use super::privileged::PrivilegedState;
use super::shard::{EpisodeEnd, Shard, StepOutput};
use super::world::{self, ObjectShapes};
use super::{ACTION_DIM, SimError};
use crate::objects::ObjectSet;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    /// After a failed grasp: open the hand and rise straight up before approaching again.
    Release,
    Approach,
    Descend,
    Close,
    Lift,
    Carry,
}

/// Gains and geometry of the script.
const KP: f32 = 4.0;
pub(crate) const KR: f32 = 2.5;
const V_MAX: f32 = 0.35;
const V_MAX_HOLDING: f32 = 0.35;
/// Palm bottom sits this far above the grasp point, minus a clearance over the object top.
const PALM_CLEARANCE: f32 = 0.04;
/// Grasp point height above the target's top while approaching (fingertips hang 4.2 cm below it).
const APPROACH_HEIGHT: f32 = 0.08;
const CLOSE_STEPS: u32 = 8;
const FINGER_CURL: f32 = 0.3;
/// Objects lower than this are pinched at the fingertips (hand-frame depth `PINCH_DEPTH`).
const PINCH_HEIGHT: f32 = 0.045;
const PINCH_DEPTH: f32 = 0.2;
/// In the bin the yaw is chosen again on this approach step, once the open fingers have settled,
/// from where they actually are in the hand frame.
const BIN_REPLAN_STEP: u32 = 5;
/// Yaws whose grasp width exceeds the narrowest by more than this are not considered in the bin
/// (3 cm rather than 1.2 cm once the clutter counted: more yaws to pass beside a neighbour; bin × 3
/// rose on all four seeds measured, by 0.00–0.02).
const BIN_WIDTH_SLACK: f32 = 0.03;
/// Clearance of the open hand (from the walls and from the clutter) that counts as enough, metres.
const BIN_CLEAR_ENOUGH: f32 = 0.02;
/// Shifts of the grasp point along the finger row (hand +x, towards the index finger) the bin replan
/// may use: the target then sits under the index finger instead of the middle one, which takes the
/// hand's far edge ~2 cm further from a wall beside a small item. The thumb follows the shift by
/// opening its opposition a little (`thumb_opposition_for`), so it still meets the target.
const BIN_ROW_SHIFTS: [f32; 3] = [0.0, 0.009, 0.018];
/// In the bin the approach point keeps the open hand's lowest point this far above the walls' top,
/// so that the hand enters the bin from above and only the vertical descent goes below the walls
/// (bin × 3 +0.009 on average over four seeds, support-contact ends 536 → 509 of 1,920).
const BIN_APPROACH_OVER_WALLS: f32 = 0.02;
/// Lowest point of the open hand below the flange (hand z): the straight middle finger's tip.
const OPEN_HAND_REACH: f32 =
    hand::JOINTS[5].anchor.z + hand::JOINTS[5].link_length + hand::JOINTS[6].link_length + hand::FINGER_RADIUS;
/// Score cost of a shift along the finger row, per metre: a shift must buy more clearance than this
/// fraction of itself (an off-centre squeeze tilts the object).
const BIN_SHIFT_COST: f32 = 0.3;
/// Once the hand has risen this far above the grasp point, a target that did not rise with it
/// (its top less than `LIFT_FOLLOW` above where it was planned) was not grasped: the script opens
/// the hand and tries again from a new plan, at most `MAX_RETRIES` times per episode.
const LIFT_CHECK_RISE: f32 = 0.05;
const LIFT_FOLLOW: f32 = 0.025;
const MAX_RETRIES: u32 = 4;
/// Steps of the `Release` phase: long enough for the fingers to open before the bin replan
/// measures the open hand's footprint (a replan on a half-open hand put fingers on the walls).
const RELEASE_STEPS: u32 = 6;
/// The descent starts only once the hand's orientation is within this of the planned one, radians:
/// a hand still turning while it descends sweeps the ends of the finger row into a bin wall.
const APPROACH_ANGLE_TOLERANCE: f32 = 0.05;

/// Tilts of the hand about its grasp axis the bin replan may use, radians: beside a wall the palm
/// (8 cm wide, 10 cm above a pinch) is what does not fit, and a tilt swings it away from the wall
/// about the grasp point while the fingertips, near that point, move little.
const BIN_TILTS: [f32; 5] = [0.0, 0.2, -0.2, 0.4, -0.4];
/// Score cost of a tilt per radian: a tilt must buy more clearance than this times itself.
const BIN_TILT_COST: f32 = 0.01;

/// One grasp point along the finger row the bin replan weighs: its shift, the thumb opposition
/// servo that follows it, and the open hand's footprint with the thumb there.
struct RowShift {
    shift: f32,
    opposition: f32,
    footprint: Vec<FootprintPoint>,
}

/// Per-env state of the scripted controller.
#[derive(Clone, Debug)]
pub struct ScriptedGrasp {
    phase: Phase,
    phase_steps: u32,
    yaw: f32,
    grasp: Vector3<f32>,
    /// Grasp point on the hand (hand frame): where the target's centre should sit so that its far
    /// side touches the thumb jaw.
    hand_point: Vector3<f32>,
    top: f32,
    /// Thumb opposition servo value: 1 swings the thumb fully opposite the middle finger, less
    /// leaves it towards the index finger (see `BIN_ROW_SHIFTS`).
    opposition: f32,
    /// Tilt of the hand about its grasp axis (see `BIN_TILTS`), radians.
    tilt: f32,
    planned: bool,
    /// Grasps given up and started again in this episode.
    retries: u32,
}

impl Default for ScriptedGrasp {
    fn default() -> Self {
        Self {
            phase: Phase::Approach,
            phase_steps: 0,
            yaw: 0.0,
            grasp: Vector3::zeros(),
            hand_point: Vector3::zeros(),
            top: 0.0,
            opposition: 1.0,
            tilt: 0.0,
            planned: false,
            retries: 0,
        }
    }
}

/// Horizontal extent of the box `corners` along the direction of yaw `psi`.
fn span_along(corners: &[Vector3<f32>; 8], psi: f32) -> f32 {
    let d = Vector3::new(psi.cos(), psi.sin(), 0.0);
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for c in corners {
        let p = c.dot(&d);
        lo = lo.min(p);
        hi = hi.max(p);
    }
    hi - lo
}

/// Height of the target's highest bounding-box corner.
fn target_top(s: &PrivilegedState) -> f32 {
    s.target_corners.iter().map(|c| c.z).fold(f32::NEG_INFINITY, f32::max)
}

/// `x` wrapped into [−π, π).
fn wrap_angle(x: f32) -> f32 {
    (x + std::f32::consts::PI).rem_euclid(2.0 * std::f32::consts::PI) - std::f32::consts::PI
}

/// Hand-frame y of the grasp point for a target `width` wide: its far side touches the thumb jaw.
fn grasp_offset_y(width: f32) -> f32 {
    (hand::FINGER_JAW_Y + 0.5 * width + 0.02).min(0.085)
}

/// Yaw of the hand's grasp axis that spans the target's narrowest horizontal width, picking of
/// the two opposite directions the one nearer the current hand yaw.
fn grasp_yaw(s: &PrivilegedState) -> (f32, f32) {
    let mut best = (f32::INFINITY, 0.0f32);
    for k in 0..60 {
        let psi = k as f32 * std::f32::consts::PI / 60.0;
        let width = span_along(&s.target_corners, psi);
        if width < best.0 - 1e-4 {
            best = (width, psi);
        }
    }
    let a = best.1;
    let b = a - std::f32::consts::PI;
    let yaw = if s.in_bin {
        // The thumb opens beyond the object's far side (+y of the hand): in the bin, put that side
        // towards the bin's middle so the open thumb does not land on a wall.
        let to_centre =
            Vector3::new(world::BIN_CENTER[0] - s.target_center.x, world::BIN_CENTER[1] - s.target_center.y, 0.0);
        if Vector3::new(a.cos(), a.sin(), 0.0).dot(&to_centre) >= 0.0 { a } else { b }
    } else {
        let hand_y = s.flange.rotation * Vector3::y();
        let current = hand_y.y.atan2(hand_y.x);
        if wrap_angle(a - current).abs() <= wrap_angle(b - current).abs() { a } else { b }
    };
    (yaw, best.0)
}

impl ScriptedGrasp {
    fn plan(&mut self, s: &PrivilegedState) {
        let top = target_top(s);
        let c = s.target_center;
        let (yaw, width) = grasp_yaw(s);
        self.yaw = yaw;
        let y = grasp_offset_y(width);
        // Low objects are pinched at the fingertips, the rest held in the middle of the fingers.
        let (hz, z) = if top - s.support_height < PINCH_HEIGHT {
            (PINCH_DEPTH, c.z.max(s.support_height + 0.006))
        } else {
            (hand::GRASP_POINT.z, (c.z.min(top - 0.02)).max(top - PALM_CLEARANCE).max(s.support_height + 0.055))
        };
        self.hand_point = Vector3::new(hand::GRASP_POINT.x, y, hz);
        self.grasp = Vector3::new(c.x, c.y, z);
        self.top = top;

        self.planned = true;
    }

    /// In the bin, a finger or the palm striking a wall's top while descending ended ~half of the
    /// episodes (a census of the support contacts: the tip 10–14 cm above the floor, at or beyond the
    /// inner wall plane). Choose, among the yaws that grasp the target about as narrowly as the
    /// narrowest and the grasp points along the finger row, the pair that keeps the open hand's
    /// footprint furthest inside the walls and off the other objects that reach above it.
    fn replan_for_clearance(&mut self, s: &PrivilegedState) {
        let footprint = open_hand_footprint(s);
        let widths: Vec<(f32, f32)> = (0..120)
            .map(|k| {
                let psi = k as f32 * std::f32::consts::PI / 60.0;
                (psi, span_along(&s.target_corners, psi))
            })
            .collect();
        let narrowest = widths.iter().map(|w| w.1).fold(f32::INFINITY, f32::min);
        // Per shift along the finger row: the thumb servo that follows it and the footprint then.
        let shifted: Vec<RowShift> = BIN_ROW_SHIFTS
            .iter()
            .map(|&shift| {
                let (opposition, delta) = thumb_opposition_for(shift);
                RowShift { shift, opposition, footprint: with_thumb_swung(&footprint, delta) }
            })
            .collect();
        let others: Vec<Outline> = s.other_corners.iter().map(Outline::of_box).collect();
        let mut best: Option<(f32, f32, f32, Vector3<f32>, f32)> = None;
        for &(psi, width) in widths.iter().filter(|w| w.1 <= narrowest + BIN_WIDTH_SLACK) {
            for &tilt in &BIN_TILTS {
                let rot = tilted_down_rotation(psi, tilt);
                for &RowShift { shift, opposition, footprint: ref swing } in &shifted {
                    let hand_point =
                        Vector3::new(hand::GRASP_POINT.x + shift, grasp_offset_y(width), self.hand_point.z);
                    // Clearance beyond `BIN_CLEAR_ENOUGH` buys nothing: then the narrower, centred,
                    // upright grasp wins, and between equals the yaw nearer the planned one (no
                    // needless half turn).
                    let gap = wall_clearance(swing, &self.grasp, &hand_point, &rot)
                        .min(clutter_clearance(swing, &self.grasp, &hand_point, &rot, &others))
                        .min(BIN_CLEAR_ENOUGH);
                    let turn = wrap_angle(psi - self.yaw).abs() / std::f32::consts::PI;
                    let score = gap
                        - 0.25 * (width - narrowest)
                        - BIN_SHIFT_COST * shift
                        - BIN_TILT_COST * tilt.abs()
                        - 1e-3 * turn;
                    if best.is_none_or(|b| score > b.0) {
                        best = Some((score, psi, tilt, hand_point, opposition));
                    }
                }
            }
        }
        if let Some((_, psi, tilt, hand_point, opposition)) = best {
            self.yaw = psi;
            self.tilt = tilt;
            self.hand_point = hand_point;
            self.opposition = opposition;
        }
    }

    /// The planned hand orientation: tool axis down, grasp axis along the yaw, tilted by `tilt`.
    pub fn hand_rotation(&self) -> nalgebra::Rotation3<f32> {
        tilted_down_rotation(self.yaw, self.tilt)
    }

    /// Height of the grasp point above the target while approaching: `APPROACH_HEIGHT` over the
    /// target's top, and in the bin at least high enough that the open hand passes over the walls.
    fn approach_height(&self, s: &PrivilegedState) -> f32 {
        let over_target = self.top + APPROACH_HEIGHT + (self.hand_point.z - hand::GRASP_POINT.z);
        if !s.in_bin {
            return over_target;
        }
        let wall_top = world::BIN_FLOOR + world::BIN_WALL_HEIGHT;
        over_target.max(wall_top + BIN_APPROACH_OVER_WALLS + (OPEN_HAND_REACH - self.hand_point.z))
    }

    /// Gives up the grasp in progress: the hand opens and rises, then a fresh plan from the target
    /// where it is then.
    fn retry(&mut self, s: &PrivilegedState) {
        let release_from = (s.flange * nalgebra::Point3::from(self.hand_point)).coords;
        self.retries += 1;
        self.plan_afresh(s);
        self.grasp.x = release_from.x;
        self.grasp.y = release_from.y;
        self.phase = Phase::Release;
    }

    /// A new plan from the approach on, as at an episode's start but keeping the retry count.
    fn plan_afresh(&mut self, s: &PrivilegedState) {
        *self = Self { retries: self.retries, ..Self::default() };
        self.plan(s);
    }

    /// Whether the hand, risen `LIFT_CHECK_RISE` or more since closing, left the target behind.
    fn lift_failed(&self, s: &PrivilegedState, grasp_point: &Vector3<f32>) -> bool {
        let top = target_top(s);
        grasp_point.z - self.grasp.z >= LIFT_CHECK_RISE && top - self.top < LIFT_FOLLOW
    }

    fn goto(&mut self, phase: Phase) {
        self.phase = phase;
        self.phase_steps = 0;
    }

    /// Grasps given up and started again in this episode (for traces).
    pub fn retries(&self) -> u32 {
        self.retries
    }

    /// Whether the hand has closed on the target and the script has begun (or given up) lifting it.
    pub fn has_closed(&self) -> bool {
        matches!(self.phase, Phase::Lift | Phase::Carry | Phase::Release)
    }

    /// Name of the current phase (for traces).
    pub fn phase_name(&self) -> &'static str {
        match self.phase {
            Phase::Release => "release",
            Phase::Approach => "approach",
            Phase::Descend => "descend",
            Phase::Close => "close",
            Phase::Lift => "lift",
            Phase::Carry => "carry",
        }
    }

    /// Actions for one control step of the env whose privileged state is `s`.
    pub fn act(&mut self, s: &PrivilegedState, cfg: &SimConfig, out: &mut [f32]) {
        if !self.planned || s.steps == 0 {
            *self = Self::default();
            self.plan(s);
        }
        if self.retries < MAX_RETRIES {
            let gp = (s.flange * nalgebra::Point3::from(self.hand_point)).coords;
            let dropped = self.phase == Phase::Carry && (gp - s.target_center).norm() >= 0.1;
            if dropped || (self.phase == Phase::Lift && self.lift_failed(s, &gp)) {
                self.retry(s);
            }
        }
        if s.in_bin && self.phase == Phase::Approach && self.phase_steps == BIN_REPLAN_STEP {
            self.replan_for_clearance(s);
        }
        let gp = (s.flange * nalgebra::Point3::from(self.hand_point)).coords;
        let top_clear = Vector3::new(self.grasp.x, self.grasp.y, self.approach_height(s));
        let err = |p: Vector3<f32>| (p - gp).norm();
        // The orientation error as a quaternion: Rotation3::scaled_axis takes acos of the trace,
        // which rounding pushes past 1 near the goal orientation and turns into NaN (3.7 % of
        // scripted steps did, and the env then zeroed the whole arm command).
        let q_err = UnitQuaternion::from_rotation_matrix(&self.hand_rotation()) * s.flange.rotation.inverse();
        let orientation_err = q_err.angle();
        let (target_point, close) = match self.phase {
            Phase::Release => {
                // Straight up over the point where the grasp failed, the hand open.
                let up = Vector3::new(self.grasp.x, self.grasp.y, top_clear.z);
                if self.phase_steps + 1 >= RELEASE_STEPS {
                    self.plan_afresh(s);
                }
                (up, false)
            }
            Phase::Approach => {
                if err(top_clear) < 0.015 && orientation_err < APPROACH_ANGLE_TOLERANCE || self.phase_steps > 40 {
                    self.goto(Phase::Descend);
                }
                (top_clear, false)
            }
            Phase::Descend => {
                if err(self.grasp) < 0.01 || self.phase_steps > 25 {
                    self.goto(Phase::Close);
                }
                (self.grasp, false)
            }
            Phase::Close => {
                if self.phase_steps >= CLOSE_STEPS {
                    self.goto(Phase::Lift);
                }
                (self.grasp, true)
            }
            Phase::Lift => {
                let up = self.grasp + Vector3::new(0.0, 0.0, 0.2);
                if err(up) < 0.02 || self.phase_steps > 20 {
                    self.goto(Phase::Carry);
                }
                (up, true)
            }
            Phase::Carry => {
                // Carry only what is held: once the target left the hand, stay put.
                let offset = gp - s.target_center;
                if offset.norm() < 0.1 { (s.goal + offset, true) } else { (gp, true) }
            }
        };
        self.phase_steps += 1;

        let mut v = (target_point - gp) * KP;
        // Move a held object gently: jerks shake it out of the compliant grip.
        let v_max = if close { V_MAX_HOLDING } else { V_MAX };
        if v.norm() > v_max {
            v *= v_max / v.norm();
        }
        let w = q_err.scaled_axis() * KR;
        let frames = kinematics::forward(&s.q);
        let qd = kinematics::resolved_rate(&frames, &gp, &Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z), 0.02);
        arm_actions_for(cfg, &s.vel_target, &qd, out);
        // The straight fingers are the jaw; the thumb squeezes the object against them, then the
        // fingers curl a little to hook around it.
        let curl = if self.phase == Phase::Close && self.phase_steps < 4 { 0.0 } else { FINGER_CURL };
        let thumb = self.opposition;
        let servos: [f32; NUM_SERVOS] =
            if close { [thumb, 1.0, curl, curl, curl] } else { [thumb, 0.0, 0.0, 0.0, 0.0] };
        for k in 0..NUM_SERVOS {
            out[6 + k] = 2.0 * servos[k] - 1.0;
        }
    }
}

/// Arm actions (`out[0..6]`) whose EMA-smoothed joint-velocity targets land on `qd`, clamped to
/// `arm_speed`: the EMA of SPEC §3 inverted from the current targets `vel_target`.
pub(crate) fn arm_actions_for(cfg: &SimConfig, vel_target: &[f32; 6], qd: &Vector6<f32>, out: &mut [f32]) {
    let a = cfg.ema_alpha.max(1e-3);
    for i in 0..6 {
        let want = qd[i].clamp(-cfg.arm_speed, cfg.arm_speed);
        out[i] = ((want - (1.0 - a) * vel_target[i]) / (a * cfg.arm_speed)).clamp(-1.0, 1.0);
    }
}

/// Outcome for one object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectResult {
    pub name: String,
    pub episodes: u32,
    pub lifted: u32,
    pub goal: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScriptedReport {
    pub lifted_rate: f32,
    pub goal_rate: f32,
    pub episodes: u32,
    pub per_object: Vec<ObjectResult>,
    /// How the episodes ended: time-out, arm contact, table contact, unstable.
    pub ends: [u32; 4],
}

fn end_index(e: EpisodeEnd) -> usize {
    match e {
        EpisodeEnd::TimeOut => 0,
        EpisodeEnd::ArmContact => 1,
        EpisodeEnd::TableContact => 2,
        EpisodeEnd::Unstable => 3,
    }
}

/// What a scripted run reports to its caller while it drives the shards.
pub trait ScriptedVisitor {
    /// Before each control step of `shard`, with the actions the script chose for it; a visitor
    /// may change them (the recorder perturbs what is executed, keeping the script's as labels).
    fn before_step(&mut self, _shard: &Shard, _actions: &mut [f32]) {}
    /// The first episode of `env` ended (later episodes of the same env are not counted).
    fn episode_done(&mut self, _object: usize, _summary: &super::shard::EpisodeSummary) {}
}

/// Drives `episodes_per_object` scripted episodes for every object of `config.split` (as the first,
/// target object; `config.objects_per_env − 1` random others join it), one shard per object with
/// one env per episode, telling `visitor` what happens.
pub fn drive_scripted(
    config: &SimConfig,
    objects: Arc<ObjectSet>,
    episodes_per_object: usize,
    seed: u64,
    visitor: &mut dyn ScriptedVisitor,
) -> Result<Vec<String>, SimError> {
    let shapes: Vec<ObjectShapes> = objects.all().iter().map(ObjectShapes::from_spec).collect::<Result<_, _>>()?;
    let shapes = Arc::new(shapes);
    let splits: Vec<_> = objects.all().iter().map(|o| o.split).collect();
    let names: Vec<String> = objects.split(config.split).iter().map(|o| o.name.clone()).collect();
    let k = episodes_per_object.max(1);
    for (oi, name) in names.iter().enumerate() {
        let mut cfg = config.clone();
        cfg.object_filter = Some(name.clone());
        let mut shard =
            Shard::with_shapes(&cfg, shapes.clone(), splits.clone(), k, seed.wrapping_add(oi as u64 * 7919))?;
        let mut ctrl = vec![ScriptedGrasp::default(); k];
        let mut done = vec![false; k];
        let mut actions = vec![0.0f32; k * ACTION_DIM];
        let mut out = StepOutput::default();
        while done.iter().any(|d| !d) {
            for e in 0..k {
                let s = shard.privileged(e);
                ctrl[e].act(&s, &cfg, &mut actions[e * ACTION_DIM..(e + 1) * ACTION_DIM]);
            }
            visitor.before_step(&shard, &mut actions);
            shard.step(&actions, &mut out);
            for f in &out.finished {
                ctrl[f.env] = ScriptedGrasp::default();
                if !done[f.env] {
                    done[f.env] = true;
                    visitor.episode_done(oi, f);
                }
            }
        }
    }
    Ok(names)
}

/// Success counts per object and by how episodes ended.
struct Tally {
    per_object: Vec<(u32, u32, u32)>,
    ends: [u32; 4],
}

impl ScriptedVisitor for Tally {
    fn episode_done(&mut self, object: usize, f: &super::shard::EpisodeSummary) {
        if self.per_object.len() <= object {
            self.per_object.resize(object + 1, (0, 0, 0));
        }
        let r = &mut self.per_object[object];
        r.0 += 1;
        r.1 += f.lifted as u32;
        r.2 += f.goal as u32;
        self.ends[end_index(f.end)] += 1;
    }
}

/// Run `episodes_per_object` scripted episodes for every object of `config.split` (as the first,
/// target object; `config.objects_per_env − 1` random others join it).
pub fn run_scripted(
    config: &SimConfig,
    objects: Arc<ObjectSet>,
    episodes_per_object: usize,
    seed: u64,
) -> Result<ScriptedReport, SimError> {
    let mut tally = Tally { per_object: Vec::new(), ends: [0; 4] };
    let names = drive_scripted(config, objects, episodes_per_object, seed, &mut tally)?;
    let per_object: Vec<ObjectResult> = names
        .into_iter()
        .enumerate()
        .map(|(i, name)| {
            let (episodes, lifted, goal) = tally.per_object.get(i).copied().unwrap_or_default();
            ObjectResult { name, episodes, lifted, goal }
        })
        .collect();
    let episodes: u32 = per_object.iter().map(|r| r.episodes).sum();
    let lifted: u32 = per_object.iter().map(|r| r.lifted).sum();
    let goal: u32 = per_object.iter().map(|r| r.goal).sum();
    let denom = episodes.max(1) as f32;
    Ok(ScriptedReport {
        lifted_rate: lifted as f32 / denom,
        goal_rate: goal as f32 / denom,
        episodes,
        per_object,
        ends: tally.ends,
    })
}

#[cfg(test)]
#[path = "scripted_tests.rs"]
mod tests;
