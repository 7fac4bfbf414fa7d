//! `/diagnostics`: what the node reports once a second.

use super::{INPUT_SOURCES, Io, Runner};
use crate::msgs::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time};
use ros2_client::rosout;
use std::collections::BTreeMap;
use std::time::Instant;

/// Counters and timing windows reported on `/diagnostics`.
#[derive(Default)]
pub(super) struct Stats {
    pub(super) step_ms: Vec<f64>,
    pub(super) cg_iterations: Vec<usize>,
    pub(super) cg_capped: u64,
    /// The last step's preconditioner, the steps that factored one (a cost of their own), and
    /// the last of them.
    pub(super) preconditioner: &'static str,
    pub(super) factors_made: u64,
    pub(super) factor_made_at_step: Option<u64>,
    /// The largest linearisation residual of the steps in this window (0 = none reported).
    pub(super) linearization_residual_max: f64,
    pub(super) window_sim: f64,
    pub(super) rejected: BTreeMap<&'static str, u64>,
    pub(super) last_rejection: String,
    pub(super) publish_failures: u64,
    pub(super) steps: u64,
    /// Per input topic (applied_force, gripper), since the start: samples that never reached
    /// the node (sequence gaps), samples over `input.max_rate`, samples taken (then applied
    /// or rejected).
    pub(super) inputs_lost: [u64; INPUT_SOURCES.len()],
    pub(super) inputs_taken: [u64; INPUT_SOURCES.len()],
    pub(super) inputs_dropped: [u64; INPUT_SOURCES.len()],
    /// Contact points beyond `contact.max_points` in this window.
    pub(super) contacts_dropped: u64,
    /// The input totals at the last report (to tell what is new).
    pub(super) inputs_reported: u64,
}

impl Runner {
    /// What stopped of the DDS stack, if anything (logged once): without its event loop
    /// nothing is sent or received; without discovery no new peer is matched.
    fn dds_threads(&mut self) -> Option<String> {
        let why = match self.participant.background_threads_alive() {
            (true, true) => return None,
            (false, _) => "DDS stopped: its event loop ended, so nothing is published or received; restart the node",
            (true, false) => "DDS discovery stopped: peers that start now are not seen; restart the node",
        };
        if !self.dds_stopped_logged {
            self.dds_stopped_logged = true;
            rosout!(self.node, ros2_client::log::LogLevel::Error, "{why}");
        }
        Some(why.into())
    }

    pub(super) fn publish_diagnostics(&mut self, now: Instant) {
        let wall = now.duration_since(self.window_start).as_secs_f64();
        let sim_dt = self.session.time() - self.stats.window_sim;
        let mut step_ms = std::mem::take(&mut self.stats.step_ms);
        step_ms.sort_by(f64::total_cmp);
        let median = step_ms.get(step_ms.len() / 2).copied().unwrap_or(0.0);
        let max = step_ms.last().copied().unwrap_or(0.0);
        let cg = std::mem::take(&mut self.stats.cg_iterations);
        let cg_mean = if cg.is_empty() {
            0.0
        } else {
            cg.iter().sum::<usize>() as f64 / cg.len() as f64
        };
        let residual_max = std::mem::take(&mut self.stats.linearization_residual_max);
        let rtf = sim_dt / wall;
        let target = self.settings.real_time_factor;
        let rejected_total: u64 = self.stats.rejected.values().sum();
        // Saturating: a publisher's sequence numbers come from the network.
        let inputs_total = self
            .stats
            .inputs_lost
            .iter()
            .chain(&self.stats.inputs_dropped)
            .fold(0u64, |a, &b| a.saturating_add(b));
        let inputs_new = inputs_total.saturating_sub(self.stats.inputs_reported);
        let record_failure = self.recording.as_ref().and_then(|r| r.recorder.failure());
        let dds = self.dds_threads();
        let (level, message) = if let Some(h) = &self.halted {
            (DiagnosticStatus::ERROR, h.clone())
        } else if let Some(why) = &dds {
            (DiagnosticStatus::ERROR, why.clone())
        } else if let Some(why) = record_failure {
            (DiagnosticStatus::ERROR, format!("recording stopped: {why}"))
        } else if self.settings.paused {
            (DiagnosticStatus::OK, "paused".to_string())
        } else if target > 0.0 && rtf < 0.9 * target {
            (
                DiagnosticStatus::WARN,
                format!("slower than requested: real-time factor {rtf:.3} of {target}"),
            )
        } else if let Some(n) = self.recording.as_ref().map(|r| r.recorder.dropped()).filter(|n| *n > 0) {
            (
                DiagnosticStatus::WARN,
                format!("the recorder fell behind: {n} messages were not recorded"),
            )
        } else if inputs_new > 0 {
            (
                DiagnosticStatus::WARN,
                format!(
                    "{inputs_new} input messages lost or over input.max_rate in the last {wall:.1} s \
                     (lost_* and dropped_* count them)"
                ),
            )
        } else if self.stats.contacts_dropped > 0 {
            (
                DiagnosticStatus::WARN,
                format!(
                    "{} contact points beyond contact.max_points left out in the last {wall:.1} s",
                    self.stats.contacts_dropped
                ),
            )
        } else if self.stats.cg_capped > 0 {
            (
                DiagnosticStatus::WARN,
                format!("{} steps hit solver.cg_max_iterations", self.stats.cg_capped),
            )
        } else {
            (DiagnosticStatus::OK, "running".to_string())
        };
        let sim = self.session.sim();
        let kv = |k: &str, v: String| KeyValue {
            key: k.into(),
            value: v,
        };
        let mut values = vec![
            kv("sim_time_s", format!("{:.6}", self.session.time())),
            kv("steps", self.stats.steps.to_string()),
            kv("step_time_median_ms", format!("{median:.4}")),
            kv("step_time_max_ms", format!("{max:.4}")),
            kv("steps_in_window", step_ms.len().to_string()),
            kv("cg_iterations_mean", format!("{cg_mean:.2}")),
            kv("cg_iterations_max", cg.iter().max().copied().unwrap_or(0).to_string()),
            kv("cg_capped_steps", self.stats.cg_capped.to_string()),
            kv("linearization_residual_max", format!("{residual_max:.3e}")),
            kv(
                "preconditioner",
                if self.stats.preconditioner.is_empty() {
                    "none"
                } else {
                    self.stats.preconditioner
                }
                .to_string(),
            ),
            kv("preconditioner_factored_steps", self.stats.factors_made.to_string()),
            kv(
                "preconditioner_factored_at_step",
                self.stats
                    .factor_made_at_step
                    .map_or_else(String::new, |s| s.to_string()),
            ),
            kv("real_time_factor", format!("{rtf:.4}")),
            kv("real_time_factor_target", format!("{target}")),
            kv("kinetic_energy_J", format!("{:.6e}", self.last_energy.kinetic)),
            kv("elastic_energy_J", format!("{:.6e}", self.last_energy.elastic)),
            kv("vertices", sim.positions().len().to_string()),
            kv("tets", sim.mesh().num_tets().to_string()),
            kv("force_slots", self.session.slots().len().to_string()),
            kv("colliders", sim.collider_names().count().to_string()),
            kv(
                "contact_vertices",
                sim.collider_loads().iter().map(|l| l.count).sum::<u32>().to_string(),
            ),
            kv(
                "max_penetration_m",
                format!(
                    "{:.3e}",
                    sim.collider_loads()
                        .iter()
                        .map(|l| l.max_penetration)
                        .fold(0.0, f64::max)
                ),
            ),
            kv("paused", self.settings.paused.to_string()),
            kv("stepping", (!self.settings.paused && self.halted.is_none()).to_string()),
            kv("rejected_inputs", rejected_total.to_string()),
        ];
        for source in INPUT_SOURCES.iter().chain(&["clock", "attach", "detach", "parameters"]) {
            values.push(kv(
                &format!("rejected_{source}"),
                self.stats.rejected.get(source).copied().unwrap_or(0).to_string(),
            ));
        }
        for (k, source) in INPUT_SOURCES.iter().enumerate() {
            values.push(kv(
                &format!("received_{source}"),
                self.stats.inputs_taken[k].to_string(),
            ));
            values.push(kv(&format!("lost_{source}"), self.stats.inputs_lost[k].to_string()));
            values.push(kv(
                &format!("dropped_{source}"),
                self.stats.inputs_dropped[k].to_string(),
            ));
        }
        values.push(kv("contact_points_dropped", self.stats.contacts_dropped.to_string()));
        let f = self.session.frames();
        values.push(kv("tf_frames", f.tf.frames().to_string()));
        values.push(kv("robot_colliders", f.robot.colliders.len().to_string()));
        values.push(kv("robot_colliders_without_transform", f.stats.missing.to_string()));
        values.push(kv("tf_delay_s", format!("{:.4}", f.delay())));
        values.push(kv("tf_lagging_steps", f.stats.lagging_steps.to_string()));
        values.push(kv("tf_worst_lag_s", format!("{:.4}", f.stats.worst_lag)));
        values.push(kv("tf_last_problem", f.stats.last_problem.clone()));
        values.push(kv("inputs_waiting_for_tf", self.session.held().to_string()));
        values.push(kv("attachments", self.session.attachments().len().to_string()));
        let clock = match f.mode {
            crate::session::ClockMode::Sim => "sim",
            crate::session::ClockMode::Wall => "wall",
            crate::session::ClockMode::External if f.origin.is_none() => "use_sim_time (waiting for /clock)",
            crate::session::ClockMode::External => "use_sim_time",
        };
        values.push(kv("clock", clock.into()));
        values.push(kv("last_rejection", self.stats.last_rejection.clone()));
        values.push(kv("publish_failures", self.stats.publish_failures.to_string()));
        if let Some(rec) = &self.recording {
            values.push(kv("record_dropped", rec.recorder.dropped().to_string()));
        }
        values.push(kv("dds", dds.unwrap_or_else(|| "running".into())));
        if let Some(live) = &self.live {
            let l = live.figures();
            values.push(kv("live_clients", l.clients.to_string()));
            values.push(kv("live_clients_refused", l.refused.to_string()));
            values.push(kv("live_messages_dropped", l.dropped.to_string()));
        }
        let msg = DiagnosticArray {
            header: Header {
                stamp: {
                    let t = self.session.ros_time_ns(self.session.time()).max(0);
                    Time {
                        sec: (t / 1_000_000_000).min(i32::MAX as i64) as i32,
                        nanosec: (t % 1_000_000_000) as u32,
                    }
                },
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level,
                name: format!("{}: simulation", ros2_client::rosout::RosoutRaw::base_name(&self.node)),
                message,
                hardware_id: self.node.fully_qualified_name(),
                values,
            }],
        };
        self.record(Io::Diagnostics, 0, &msg);
        if self.outputs.diagnostics.publish(msg).is_err() {
            self.stats.publish_failures += 1;
        }
        self.stats.cg_capped = 0;
        self.stats.contacts_dropped = 0;
        self.stats.inputs_reported = inputs_total;
        self.stats.window_sim = self.session.time();
        self.window_start = now;
    }
}
