//! How the robot's colliders follow their links: the lookup time that trails the step by an
//! adaptive delay (a jitter buffer over the TF stream), and the colliders' set and motion.

use super::Session;
use super::frames::{ClockMode, ns};
use crate::tf::TfError;
use ductile_core::Collider;

impl Session {
    /// The TF frames followed: the robot's links, and the frames attachments hold to that are
    /// not colliders.
    fn followed(&self) -> impl Iterator<Item = &str> {
        let links = self.frames.robot.colliders.iter().map(|c| c.link.as_str());
        let held = self
            .attachments
            .iter()
            .filter(|a| self.sim.collider_pose(&a.frame, 0.0).is_none())
            .map(|a| a.frame.as_str());
        links.chain(held)
    }

    /// Moves the robot's colliders to where their links are at the end of the coming step.
    ///
    /// TF always comes a little after the robot moved, and unevenly. So the colliders follow
    /// the robot's path as its transforms give it, interpolated at a lookup time that trails
    /// the step by an adaptive delay, as a jitter buffer does: when the transform for the
    /// lookup time has not come, the delay grows to land on the newest one (the colliders
    /// hold there rather than jump when the next one comes); while they come in time it
    /// shrinks by 1 % of a step per step. It grows to at most `tf.max_lag`, beyond which the
    /// newest transforms are used and the lag counted in `/diagnostics`; a forward clock jump
    /// it takes whole (see `apply_clock`) and then shrinks ten times as fast. Under `clock:
    /// wall` and `use_sim_time` the lookup time is ROS time; under the node's own clock the
    /// robot's stamps are on another timeline, and the offset between the two is taken from
    /// the first transform (and again after the robot's clock jumped). A collider whose link
    /// has no transform yet is left out of the scene until it has one.
    pub(super) fn follow_frames(&mut self) {
        if self.followed().next().is_none() {
            return;
        }
        let now = self.time();
        let h = self.sim.params().time_step;
        let step_end = self.ros_time_ns(now + h);
        let tf = &self.frames.tf;
        let world = self.world_frame.as_str();
        if self.frames.mode == ClockMode::Sim && self.frames.tf_offset.is_none() {
            // The robot's clock against ours: its newest transform is for now.
            let newest = self
                .followed()
                .find_map(|l| tf.lookup(world, l, None).ok().and_then(|(_, t)| t));
            self.frames.tf_offset = newest.map(|t| t - step_end);
        }
        let at = self.frames.lookup_time(step_end);
        let late = self
            .followed()
            .filter_map(|l| match tf.lookup(world, l, Some(at)) {
                Err(TfError::Future { by, .. }) => Some(ns(by)),
                _ => None,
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
            // (At least 1 ns a step: at time steps below 50 ns a share of the step rounds to 0.)
            None if f.delay > max_delay => f.delay = (f.delay - ns(0.1 * h).max(1)).max(max_delay),
            None => f.delay = (f.delay - ns(0.01 * h).max(1)).max(0),
        }
        let lookup_at = f.lookup_time(step_end);
        // Each robot collider's pose (None: no transform yet), into a buffer kept between steps.
        let mut poses = std::mem::take(&mut self.frames.poses);
        poses.clear();
        let (mut missing, mut jumped) = (0, false);
        for c in &self.frames.robot.colliders {
            // Outside the samples held (the delay is still adapting, or the transforms of one
            // message carry stamps a little apart) the nearest sample is used.
            let nearest = || self.frames.tf.lookup_nearest(world, &c.link, lookup_at);
            let found = match self.frames.tf.lookup(world, &c.link, Some(lookup_at)) {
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
                Ok(link) => poses.push(Some(link * c.origin)),
                Err(e) => {
                    missing += 1;
                    problem = Some(format!("'{}': {e}", c.link));
                    poses.push(None);
                }
            }
        }
        let f = &mut self.frames;
        if jumped {
            f.tf_offset = None;
            f.delay = 0;
        }
        f.stats.missing = missing;
        if let Some(p) = problem {
            f.stats.last_problem = p;
        }
        let changed = poses.iter().zip(&f.in_scene).any(|(p, &was)| p.is_some() != was);
        if changed {
            // The set in the scene changed: rebuild it (colliders already there keep their
            // motion).
            let friction = f.friction;
            let set: Vec<Collider> = f
                .robot
                .colliders
                .iter()
                .zip(&poses)
                .filter_map(|(c, p)| {
                    p.map(|pose| Collider {
                        name: c.name.clone(),
                        shape: c.shape.clone(),
                        pose,
                        friction,
                    })
                })
                .collect();
            if self.sim.set_robot_colliders(&set).is_ok() {
                self.frames.in_scene = poses.iter().map(Option::is_some).collect();
                self.input_changed = true;
            }
        } else {
            // The colliders in the scene, in order: those with a pose.
            poses.retain(Option::is_some);
            self.sim.move_robot(&poses, now + h);
        }
        self.frames.poses = poses;
    }
}
