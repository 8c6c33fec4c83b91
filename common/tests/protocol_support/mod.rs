//! Valid sample messages of every kind, shared by the protocol round-trip and fuzz tests.
#![allow(dead_code)]

use std::collections::BTreeMap;

use promptpick_common::protocol::*;

pub type TestResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

/// Deterministic filler values so samples differ field to field.
pub fn ramp(n: usize, scale: f32) -> Vec<f32> {
    (0..n).map(|i| (i as f32 * 0.37).sin() * scale).collect()
}

pub fn rollout(t: u32, m: u32, d: u32, a: u32, hidden: Option<u32>) -> RolloutChunk {
    let (tu, mu, du, au) = (t as u64, m as u64, d as u64, a as u64);
    let tm = (t * m) as usize;
    let f32s =
        |shape: &[u64], n: usize, s: f32| Tensor::from_f32(shape, &ramp(n, s)).expect("sample shape matches its data");
    let flags = |every: usize| {
        let v: Vec<u8> = (0..tm).map(|i| u8::from(i % every == every - 1)).collect();
        Tensor::from_u8(&[tu, mu], &v).expect("sample shape matches its data")
    };
    RolloutChunk {
        run_id: "run-1".into(),
        actor_id: "actor-0".into(),
        chunk_seq: 7,
        policy_version: 3,
        num_envs: m,
        num_steps: t,
        obs: f32s(&[tu, mu, du], tm * d as usize, 1.0),
        actions: f32s(&[tu, mu, au], tm * a as usize, 0.5),
        log_probs: f32s(&[tu, mu], tm, -2.0),
        values: f32s(&[tu, mu], tm, 3.0),
        rewards: f32s(&[tu, mu], tm, 0.1),
        terminated: flags(5),
        truncated: flags(7),
        truncation_values: Some(f32s(&[tu, mu], tm, 2.0)),
        last_obs: f32s(&[mu, du], (m * d) as usize, 1.5),
        last_values: f32s(&[mu], m as usize, 2.5),
        initial_state: hidden.map(|h| RecurrentState {
            h: f32s(&[2, mu, h as u64], (2 * m * h) as usize, 0.3),
            c: f32s(&[2, mu, h as u64], (2 * m * h) as usize, 0.7),
        }),
        episodes: vec![EpisodeSummary {
            env: m - 1,
            episode_return: 12.5,
            length: 100,
            reward_terms: BTreeMap::from([("lift".into(), 4.0), ("alive".into(), 1.0)]),
            lifted: true,
            goal: false,
            end_reason: EndReason::TimeOut,
            object: "003_cracker_box".into(),
            head_start_steps: 7,
        }],
        collect_seconds: 0.25,
    }
}

pub fn distill_chunk(t: u32, m: u32, n: u32) -> DistillChunk {
    let (tu, mu, nu) = (t as u64, m as u64, n as u64);
    let tm = (t * m) as usize;
    let f32s = |shape: &[u64], len: usize, s: f32| {
        Tensor::from_f32(shape, &ramp(len, s)).expect("sample shape matches its data")
    };
    let flags = |every: usize| {
        let v: Vec<u8> = (0..tm).map(|i| u8::from(i % every == every - 1)).collect();
        Tensor::from_u8(&[tu, mu], &v).expect("sample shape matches its data")
    };
    let cloud: Vec<half::f16> = ramp(tm * n as usize * 4, 0.8).into_iter().map(half::f16::from_f32).collect();
    DistillChunk {
        run_id: "run-1".into(),
        actor_id: "actor-0".into(),
        chunk_seq: 2,
        policy_version: 4,
        num_envs: m,
        num_steps: t,
        proprio: f32s(&[tu, mu, 43], tm * 43, 1.0),
        cloud: Tensor::from_f16(&[tu, mu, nu, 4], &cloud).expect("sample shape matches its data"),
        teacher_mean: f32s(&[tu, mu, 11], tm * 11, 0.5),
        student_action: f32s(&[tu, mu, 11], tm * 11, 0.4),
        teacher_executed: flags(3),
        done: flags(4),
        beta: 0.25,
        episodes: Vec::new(),
        collect_seconds: 0.5,
        render_seconds: 0.1,
        segmenter_seconds: 0.2,
        failed_masks: 1,
    }
}

pub fn actor_joined() -> ActorJoined {
    ActorJoined {
        run_id: "run-1".into(),
        actor_id: "actor-0".into(),
        pid: 4242,
        hostname: "node-a".into(),
        num_envs: 16,
        obs_dim: 205,
        action_dim: 11,
        policy_version: 0,
    }
}

pub fn weights(n_bytes: usize) -> WeightsPublished {
    WeightsPublished {
        run_id: "run-1".into(),
        version: 9,
        iteration: 9,
        net: r#"{"kind":"mlp","hidden":[768,512,256]}"#.into(),
        safetensors: (0..n_bytes).map(|i| (i * 31 % 251) as u8).collect(),
        published_unix_ns: 1_765_000_000_000_000_000,
        consumed_chunks: [("actor-0".to_string(), 41), ("actor-1".to_string(), 7)].into_iter().collect(),
    }
}

pub fn run_control() -> RunControl {
    RunControl { run_id: "run-1".into(), command: ControlCommand::Pause, reason: "checkpoint".into() }
}

pub fn mask_request(w: u32, h: u32) -> MaskRequest {
    let n = (w * h) as usize;
    let (wu, hu) = (w as u64, h as u64);
    let colour: Vec<u8> = (0..n * 3).map(|i| (i % 256) as u8).collect();
    let ids: Vec<u16> = (0..n).map(|i| (i % 4) as u16).collect();
    let frame = Frame {
        width: w,
        height: h,
        colour: Tensor::from_u8(&[hu, wu, 3], &colour).expect("sample colour"),
        depth: Some(Tensor::from_f32(&[hu, wu], &ramp(n, 1.0)).expect("sample depth")),
        ground_truth: Some(GroundTruth {
            instance_ids: Tensor::from_u16(&[hu, wu], &ids).expect("sample ids"),
            target_id: 2,
        }),
    };
    let stream = |env| StreamId { client: "actor-0".into(), env, episode: 5 };
    MaskRequest {
        request_id: 77,
        queries: vec![
            FrameQuery {
                stream: stream(0),
                frame_index: 0,
                frame: frame.clone(),
                prompt: Some(Prompt::Box { x_min: 1.0, y_min: 1.5, x_max: 3.0, y_max: 2.0 }),
            },
            FrameQuery {
                stream: stream(1),
                frame_index: 0,
                frame: frame.clone(),
                prompt: Some(Prompt::Points { points: vec![PromptPoint { x: 2.0, y: 1.0, foreground: true }] }),
            },
            FrameQuery {
                stream: stream(2),
                frame_index: 3,
                frame: Frame { depth: None, ground_truth: None, ..frame },
                prompt: Some(Prompt::Text { text: "the red mug".into() }),
            },
        ],
    }
}

pub fn mask_reply(w: u32, h: u32) -> MaskReply {
    let pixels: Vec<bool> = (0..w * h).map(|i| i % 3 == 0).collect();
    MaskReply {
        request_id: 77,
        error: None,
        outcomes: vec![
            MaskOutcome {
                stream: StreamId { client: "actor-0".into(), env: 0, episode: 5 },
                frame_index: 0,
                mask: Some(BitMask::pack(w, h, &pixels).expect("sample mask")),
                score: 0.93,
                error: None,
            },
            MaskOutcome {
                stream: StreamId { client: "actor-0".into(), env: 1, episode: 5 },
                frame_index: 0,
                mask: None,
                score: 0.0,
                error: Some(ReplyError {
                    code: ErrorCode::BadPrompt,
                    message: "box x_max 900 outside the 640-pixel image".into(),
                }),
            },
        ],
        timing: ServiceTiming { queue_us: 120, model_us: 3400, batch_frames: 8 },
    }
}

pub fn heartbeat() -> Heartbeat {
    Heartbeat {
        run_id: "run-1".into(),
        role: Role::Actor,
        id: "actor-0".into(),
        pid: 4242,
        seq: 12,
        uptime_seconds: 12.5,
        policy_version: 3,
        num_envs: 16,
        rate_per_second: 1800.0,
    }
}

pub fn learner_progress() -> LearnerProgress {
    LearnerProgress {
        run_id: "run-1".into(),
        stage: Stage::Teacher,
        iteration: 40,
        version: 41,
        env_steps: 1_310_720,
        steps_per_second: 2100.0,
        wall_seconds: 624.0,
        episodes: 64,
        mean_return: 35.2,
        mean_length: 88.0,
        lifted_rate: 0.4,
        goal_rate: 0.2,
        reward_terms: BTreeMap::from([("lift".into(), 12.0)]),
        losses: BTreeMap::from([("policy_loss".into(), -0.01), ("approx_kl".into(), 0.012)]),
        live_actors: 2,
        mean_policy_lag: 0.5,
        dropped_chunks: 0,
    }
}

/// A `w × h` RGB-D frame of a robot camera with its calibration.
pub fn camera_frame(w: u32, h: u32) -> CameraFrame {
    let n = (w * h) as usize;
    let (wu, hu) = (w as u64, h as u64);
    let colour: Vec<u8> = (0..n * 3).map(|i| (i * 7 % 256) as u8).collect();
    let depth: Vec<f32> = ramp(n, 0.4).into_iter().map(|d| 0.8 + d).collect();
    CameraFrame {
        stamp_unix_ns: 1_765_000_000_123_000_000,
        width: w,
        height: h,
        depth: Tensor::from_f32(&[hu, wu], &depth).expect("sample depth"),
        colour: Some(Tensor::from_u8(&[hu, wu, 3], &colour).expect("sample colour")),
        intrinsics: CameraIntrinsics { fx: 72.4, fy: 72.4, cx: w as f32 / 2.0, cy: h as f32 / 2.0 },
        base_from_camera: CameraPose {
            translation: [1.25, 0.0, 0.75],
            rotation_xyzw: [0.653_281_5, 0.653_281_5, -0.270_598, -0.270_598],
        },
    }
}

pub fn joint_state() -> JointState {
    JointState {
        stamp_unix_ns: 1_765_000_000_125_000_000,
        arm_positions: [0.0, -1.2, 1.6, -1.9, -1.57, 0.0],
        arm_velocities: [0.01, -0.02, 0.0, 0.0, 0.03, -0.01],
        arm_velocity_targets: [0.0, -0.05, 0.02, 0.0, 0.0, 0.0],
        servo_targets: [0.0, 0.1, 0.5, 0.5, 1.0],
    }
}

pub fn policy_prompt() -> PolicyPrompt {
    PolicyPrompt {
        stamp_unix_ns: 1_765_000_000_100_000_000,
        episode: 42,
        prompt: Prompt::Box { x_min: 31.0, y_min: 22.5, x_max: 44.0, y_max: 35.0 },
        goal: [0.45, -0.1, 0.3],
    }
}

pub fn policy_action() -> PolicyAction {
    PolicyAction {
        seq: 17,
        episode: 42,
        step: 16,
        action: [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7, -0.8, 0.9, -1.0, 1.0],
        policy: "student-000040.safetensors".into(),
        frame_stamp_unix_ns: 1_765_000_000_123_000_000,
        joints_stamp_unix_ns: 1_765_000_000_125_000_000,
        published_unix_ns: 1_765_000_000_131_000_000,
        mask_score: 0.87,
        mask_points: 58,
    }
}

/// One valid encoding of every kind, small enough for fast fuzzing.
pub fn all_encoded() -> Vec<(MessageKind, Vec<u8>)> {
    let enc = |r: Result<Vec<u8>, ProtocolError>| r.expect("sample encodes");
    vec![
        (MessageKind::ActorJoined, enc(encode(&actor_joined()))),
        (MessageKind::RolloutChunk, enc(encode(&rollout(3, 2, 4, 2, Some(3))))),
        (MessageKind::RolloutChunk, enc(encode(&rollout(2, 1, 3, 1, None)))),
        (MessageKind::WeightsPublished, enc(encode(&weights(64)))),
        (MessageKind::RunControl, enc(encode(&run_control()))),
        (MessageKind::MaskRequest, enc(encode(&mask_request(4, 3)))),
        (MessageKind::MaskReply, enc(encode(&mask_reply(5, 3)))),
        (MessageKind::Heartbeat, enc(encode(&heartbeat()))),
        (MessageKind::LearnerProgress, enc(encode(&learner_progress()))),
        (MessageKind::DistillChunk, enc(encode(&distill_chunk(3, 2, 8)))),
        (MessageKind::CameraFrame, enc(encode(&camera_frame(4, 3)))),
        (MessageKind::JointState, enc(encode(&joint_state()))),
        (MessageKind::PolicyPrompt, enc(encode(&policy_prompt()))),
        (MessageKind::PolicyAction, enc(encode(&policy_action()))),
    ]
}

/// Decodes `bytes` as a `kind` message and, on success, re-encodes it (the canonical bytes).
pub fn decode_as(kind: MessageKind, bytes: &[u8]) -> Result<Vec<u8>, ProtocolError> {
    fn via<T: WireMessage>(bytes: &[u8]) -> Result<Vec<u8>, ProtocolError> {
        encode(&decode::<T>(bytes)?)
    }
    match kind {
        MessageKind::ActorJoined => via::<ActorJoined>(bytes),
        MessageKind::RolloutChunk => via::<RolloutChunk>(bytes),
        MessageKind::WeightsPublished => via::<WeightsPublished>(bytes),
        MessageKind::RunControl => via::<RunControl>(bytes),
        MessageKind::MaskRequest => via::<MaskRequest>(bytes),
        MessageKind::MaskReply => via::<MaskReply>(bytes),
        MessageKind::Heartbeat => via::<Heartbeat>(bytes),
        MessageKind::LearnerProgress => via::<LearnerProgress>(bytes),
        MessageKind::DistillChunk => via::<DistillChunk>(bytes),
        MessageKind::CameraFrame => via::<CameraFrame>(bytes),
        MessageKind::JointState => via::<JointState>(bytes),
        MessageKind::PolicyPrompt => via::<PolicyPrompt>(bytes),
        MessageKind::PolicyAction => via::<PolicyAction>(bytes),
    }
}
