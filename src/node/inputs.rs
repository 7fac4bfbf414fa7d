//! The node's inputs as they arrive: the input topics drained between steps (each message
//! counted, rate-limited and recorded as received, then applied), and the clock's part before
//! a step.

use super::{INPUT_SOURCES, Io, MAX_DRAIN, Runner, clock_msg, wall_ros_time};
use crate::input::Input;
use crate::session::ClockMode;
use std::time::{Duration, Instant};

impl Runner {
    /// Takes the messages waiting on the input topics and applies them (before the services
    /// of this round), each recorded as received, accepted or not: a replay rejects it the
    /// same way.
    pub(super) fn drain_inputs(&mut self) {
        self.drain_frames();
        for _ in 0..MAX_DRAIN {
            match self.force_sub.take() {
                Ok(Some((msg, info))) => {
                    if self.admit(0, &info) {
                        self.record(Io::Force, 0, &msg);
                        self.apply(Input::Force(msg));
                    }
                }
                Ok(None) => break,
                Err(e) => self.reject("applied_force", format!("undecodable message: {e:?}")),
            }
        }
        for _ in 0..MAX_DRAIN {
            match self.gripper_sub.take() {
                Ok(Some((msg, info))) => {
                    if self.admit(1, &info) {
                        self.record(Io::Gripper, 0, &msg);
                        self.apply(Input::Gripper(msg));
                    }
                }
                Ok(None) => break,
                Err(e) => self.reject("gripper", format!("undecodable message: {e:?}")),
            }
        }
    }

    /// Takes the robot's transforms, its description and (under `use_sim_time`) the clock.
    fn drain_frames(&mut self) {
        for (k, is_static) in [(2, false), (3, true)] {
            for _ in 0..MAX_DRAIN {
                let sub = if is_static { &self.tf_static_sub } else { &self.tf_sub };
                match sub.take() {
                    Ok(Some((msg, info))) => {
                        if self.admit(k, &info) {
                            let io = if is_static { Io::TfStatic } else { Io::Tf };
                            self.record(io, 0, &msg);
                            self.apply(if is_static {
                                Input::TfStatic(msg)
                            } else {
                                Input::Tf(msg)
                            });
                        }
                    }
                    Ok(None) => break,
                    Err(e) => self.reject(INPUT_SOURCES[k], format!("undecodable message: {e:?}")),
                }
            }
        }
        while let Some(sub) = &self.description_sub {
            match sub.take() {
                Ok(Some((msg, info))) => {
                    if self.admit(4, &info) {
                        self.record(Io::RobotDescription, 0, &msg);
                        let links = self.session.frames().robot.colliders.len();
                        match self.session.apply(&Input::RobotDescription(msg)) {
                            Ok(_) => {
                                let m = &self.session.frames().robot;
                                let text = format!(
                                    "robot '{}': {} colliders from its URDF (was {links}): {}",
                                    m.name,
                                    m.colliders.len(),
                                    m.colliders
                                        .iter()
                                        .map(|c| c.name.as_str())
                                        .collect::<Vec<_>>()
                                        .join(", ")
                                );
                                self.info(&text);
                            }
                            Err(e) => self.reject(
                                "robot_description",
                                format!("{e}; the robot's colliders stay as they were"),
                            ),
                        }
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    self.reject("robot_description", format!("undecodable message: {e:?}"));
                    break;
                }
            }
        }
        for _ in 0..MAX_DRAIN {
            let Some(sub) = &self.clock_sub else { break };
            {
                match sub.take() {
                    Ok(Some((c, _))) if c.clock.nanosec < 1_000_000_000 => {
                        self.latest_clock = Some(c.clock.sec as i64 * 1_000_000_000 + c.clock.nanosec as i64);
                    }
                    Ok(Some((c, _))) => {
                        let reason = format!("clock.nanosec {} is not below 1e9", c.clock.nanosec);
                        self.reject("clock", reason)
                    }
                    Ok(None) => break,
                    Err(e) => {
                        self.reject("clock", format!("undecodable message: {e:?}"));
                        break;
                    }
                }
            }
        }
    }

    /// Counts the samples of input `k` ([`INPUT_SOURCES`]) lost before this one, and whether
    /// this one is within `input.max_rate` (else it is counted as dropped).
    fn admit(&mut self, k: usize, info: &ros2_client::MessageInfo) -> bool {
        let lost = self.input_gaps[k].observe(info.publisher_gid(), info.sequence_number());
        self.stats.inputs_lost[k] = self.stats.inputs_lost[k].saturating_add(lost);
        let admitted = self.input_limits[k].admit(Instant::now());
        if admitted {
            self.stats.inputs_taken[k] += 1;
        } else {
            self.stats.inputs_dropped[k] += 1;
        }
        admitted
    }

    /// The clock's part before a step: under `clock: wall`, the wall clock anchors simulation
    /// time (first, and after a pause or a lag); under `use_sim_time`, the step waits until
    /// `/clock` has reached its end (never ahead of it), polling for 2 ms at a time so that
    /// inputs and services are still served. Anchoring clock inputs are recorded.
    pub(super) fn clock_allows_step(&mut self) -> bool {
        let clock = match self.session.frames().mode {
            ClockMode::Sim => return true,
            ClockMode::Wall => Some(wall_ros_time()),
            ClockMode::External => self.latest_clock,
        };
        if let Some(now) = clock {
            let c = clock_msg(now);
            match self.session.apply(&Input::Clock(c.clone())) {
                Ok(crate::session::Applied::Clock { anchored: true }) => {
                    self.record(Io::Clock, 0, &c);
                    self.anchor = (Instant::now(), self.session.time());
                }
                Ok(_) => {}
                Err(e) => self.reject("clock", e.to_string()),
            }
        }
        if self.session.frames().mode != ClockMode::External {
            return true;
        }
        let h = self.session.sim().params().time_step;
        let end = self.session.ros_time_ns(self.session.time() + h);
        if clock.is_some_and(|c| c >= end) {
            return true;
        }
        self.events.clear();
        let _ = self.poll.poll(&mut self.events, Some(Duration::from_millis(2)));
        false
    }
}
