//! How the robot's colliders follow their links: the lookup time that trails the step by an
//! adaptive delay (a jitter buffer over the TF stream), and the colliders' set and motion.

use super::Session;
use super::frames::{ClockMode, ns};
use crate::tf::TfError;
use ductile_core::Collider;
use nalgebra::Isometry3;

impl Session {
    /// Moves the robot's colliders to where their links are at the end of the coming step.
    ///
    /// TF always comes a little after the robot moved, and unevenly. So the colliders follow
    /// the robot's path as its transforms give it, interpolated at a lookup time that trails
    /// the step by an adaptive delay, as a jitter buffer does: when the transform for the
    /// lookup time is not there yet, the delay grows (by a quarter step per step, so the
    /// colliders slow down rather than jump) and the colliders hold at the newest transform;
    /// when it is there, the delay shrinks slowly back. The delay is at most `tf.max_lag`;
    /// beyond it the newest transform is used and the lag counted in `/diagnostics`. Under
    /// `clock: wall` and `use_sim_time` the lookup time is ROS time; under the node's own
    /// clock the robot's stamps are on another timeline, and the offset between the two is
    /// taken from the first transform (and again after the robot's clock jumped). A collider
    /// whose link has no transform yet is left out of the scene until it has one.
    pub(super) fn follow_frames(&mut self) {
        // The frames followed: the robot's links, and the TF frames attachments hold to.
        let mut links: Vec<String> = self.frames.robot.colliders.iter().map(|c| c.link.clone()).collect();
        links.extend(
            self.attachments
                .iter()
                .filter(|a| self.sim.collider_pose(&a.frame, 0.0).is_none())
                .map(|a| a.frame.clone()),
        );
        if links.is_empty() {
            return;
        }
        let now = self.time();
        let h = self.sim.params().time_step;
        let step_end = self.ros_time_ns(now + h);
        if self.frames.mode == ClockMode::Sim && self.frames.tf_offset.is_none() {
            // The robot's clock against ours: its newest transform is for now.
            let newest = links.iter().find_map(|l| {
                self.frames
                    .tf
                    .lookup(&self.world_frame, l, None)
                    .ok()
                    .and_then(|(_, t)| t)
            });
            self.frames.tf_offset = newest.map(|t| t - step_end);
        }
        // The delay grows to how late the newest transforms are (the lookup lands on them, so
        // the colliders hold there rather than jump when the next one comes), up to
        // tf.max_lag, and shrinks back by 1% of a step per step while they come in time.
        let base = self.frames.lookup_time(step_end) + self.frames.delay;
        let late = links
            .iter()
            .filter_map(|l| {
                match self
                    .frames
                    .tf
                    .lookup(&self.world_frame, l, Some(base - self.frames.delay))
                {
                    Err(TfError::Future { by, .. }) => Some(ns(by)),
                    _ => None,
                }
            })
            .max();
        let max_delay = ns(self.frames.max_lag);
        let f = &mut self.frames;
        let mut problem = None;
        match late {
            Some(by) => {
                // Up to tf.max_lag; a delay already longer (the clock jumped) is not cut.
                f.delay = (f.delay + by).min(max_delay.max(f.delay));
                if f.delay >= max_delay {
                    f.stats.lagging_steps += 1;
                    f.stats.worst_lag = f.stats.worst_lag.max((f.delay + by) as f64 * 1e-9);
                    problem = Some(format!(
                        "the robot's transforms lag the step by more than tf.max_lag = {} s: the newest are used",
                        f.max_lag
                    ));
                }
            }
            // Beyond tf.max_lag (after a clock jump) it shrinks ten times as fast: the colliders
            // run 10 % fast until they have caught up.
            None if f.delay > max_delay => f.delay = (f.delay - ns(0.1 * h)).max(max_delay),
            None => f.delay = (f.delay - ns(0.01 * h)).max(0),
        }
        let lookup_at = base - f.delay;
        let mut placed = Vec::with_capacity(f.robot.colliders.len());
        let (mut missing, mut jumped) = (0, false);
        for (k, c) in self.frames.robot.colliders.iter().enumerate() {
            // Outside the samples held (the delay is still adapting, or the transforms of one
            // message carry stamps a little apart) the nearest sample is used.
            let nearest = || self.frames.tf.lookup_nearest(&self.world_frame, &c.link, lookup_at);
            let found = match self.frames.tf.lookup(&self.world_frame, &c.link, Some(lookup_at)) {
                Ok((pose, _)) => Ok(pose),
                Err(TfError::Future { .. }) => nearest(),
                Err(TfError::Past { by, .. }) => {
                    // Far behind all that is held under the node's own clock: the robot's clock
                    // jumped, and the offset is taken again.
                    jumped |= self.frames.mode == ClockMode::Sim && by > self.frames.max_lag;
                    nearest()
                }
                Err(e) => Err(e),
            };
            match found {
                Ok(pose) => placed.push((k, pose)),
                Err(e) => {
                    missing += 1;
                    problem = Some(format!("'{}': {e}", c.link));
                }
            }
        }
        let f = &mut self.frames;
        if jumped {
            f.tf_offset = None;
            f.delay = 0;
        }
        f.stats.missing = missing;
        f.stats.delay = f.delay as f64 * 1e-9;
        if let Some(p) = problem {
            f.stats.last_problem = p;
        }
        // The set in the scene changed: rebuild it (colliders already there keep their motion).
        let in_scene: Vec<bool> = (0..f.robot.colliders.len())
            .map(|k| placed.iter().any(|p| p.0 == k))
            .collect();
        let set: Vec<Collider> = placed
            .iter()
            .map(|&(k, pose)| self.robot_collider(&self.frames.robot.colliders[k], pose))
            .collect();
        if in_scene != self.frames.in_scene {
            if self.sim.set_robot_colliders(&set).is_ok() {
                self.frames.in_scene = in_scene;
                self.input_changed = true;
            }
            return;
        }
        let poses: Vec<Option<Isometry3<f64>>> = set.iter().map(|c| Some(c.pose)).collect();
        self.sim.move_robot(&poses, now + h);
    }
}
