//! A transform buffer as tf2 keeps one: per child frame, its parent and a time-ordered list of
//! its pose in the parent (`/tf`), or one timeless pose (`/tf_static`); any frame looked up in
//! any other at a stamp through the tree, with translation interpolated linearly and rotation
//! by slerp between the two samples around the stamp. Stamps are ROS time in nanoseconds.
//!
//! As in tf2: a frame has one parent (a sample naming another parent re-parents it, and its
//! older samples go); samples older than the buffer's duration behind the frame's newest are
//! dropped; stamp `None` ("0" in a message) asks for the latest time every dynamic link on the
//! path has; errors say which frame is unknown, which trees are not connected, by how much a
//! lookup would extrapolate, or where the tree loops.
//!
//! Everything is bounded: [`MAX_FRAMES`] frames, [`MAX_SAMPLES`] samples per frame, frame names
//! of at most [`MAX_FRAME_NAME`] bytes, translations within [`MAX_TRANSLATION`], and paths of
//! at most [`MAX_FRAMES`] links.

use crate::msgs::TransformStamped;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use std::collections::{HashMap, VecDeque};

/// Most frames the buffer holds; a transform that would add one more is refused.
pub const MAX_FRAMES: usize = 4096;
/// Most samples kept per frame (the oldest go first): 10 s of a 1 kHz stream.
pub const MAX_SAMPLES: usize = 10_000;
/// Longest frame name [bytes].
pub const MAX_FRAME_NAME: usize = 256;
/// Largest translation component of a transform [m]: room for a map or an Earth-centred
/// frame (6.4e6 m), refusing what is a unit mistake.
pub const MAX_TRANSLATION: f64 = 1e9;
/// How far from 1 a quaternion's norm may be: as for every pose the node takes (tf2 refuses a
/// denormalised quaternion too).
pub use crate::colliders::QUATERNION_NORM_TOLERANCE;

/// A stamp [ns of ROS time].
pub type Stamp = i64;

/// Why a transform was refused or a lookup failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    #[error("frame '{0}' does not exist (no transform names it)")]
    UnknownFrame(String),
    #[error(
        "'{source_frame}' and '{target}' are not part of the same tree (their roots are '{source_root}' and '{target_root}')"
    )]
    NotConnected {
        source_frame: String,
        target: String,
        source_root: String,
        target_root: String,
    },
    #[error(
        "lookup would extrapolate {by:.6} s into the future: the latest transform of '{frame}' is for {latest:.6} s, the lookup is for {requested:.6} s"
    )]
    Future {
        frame: String,
        by: f64,
        latest: f64,
        requested: f64,
    },
    #[error(
        "lookup would extrapolate {by:.6} s into the past: the oldest transform of '{frame}' kept is for {oldest:.6} s, the lookup is for {requested:.6} s"
    )]
    Past {
        frame: String,
        by: f64,
        oldest: f64,
        requested: f64,
    },
    #[error("the tree has a loop through '{0}'")]
    Loop(String),
    #[error("transform '{parent}' -> '{child}': {reason}")]
    Invalid {
        parent: String,
        child: String,
        reason: String,
    },
}

/// One child frame's link to its parent.
#[derive(Debug, Clone)]
struct Link {
    parent: usize,
    /// `/tf_static`: one timeless pose.
    is_static: bool,
    /// Ascending in stamp, at least one.
    samples: VecDeque<(Stamp, Isometry3<f64>)>,
}

/// The transform tree.
#[derive(Debug, Clone)]
pub struct TfBuffer {
    duration: Stamp,
    names: Vec<String>,
    ids: HashMap<String, usize>,
    /// Per frame: its link to its parent (`None` for a root).
    links: Vec<Option<Link>>,
}

fn seconds(t: Stamp) -> f64 {
    t as f64 * 1e-9
}

/// The pose a `TransformStamped` gives, if its values are finite and its quaternion a unit one
/// (then normalised).
pub fn isometry(t: &crate::msgs::Transform) -> Result<Isometry3<f64>, String> {
    let (v, q) = (&t.translation, &t.rotation);
    if ![v.x, v.y, v.z].iter().all(|x| x.is_finite()) {
        return Err(format!("translation is not finite: {:?}", [v.x, v.y, v.z]));
    }
    if [v.x, v.y, v.z].iter().any(|x| x.abs() > MAX_TRANSLATION) {
        return Err(format!(
            "translation {:?} is beyond {MAX_TRANSLATION:e} m (a unit mistake?)",
            [v.x, v.y, v.z]
        ));
    }
    let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if !norm.is_finite() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(format!("rotation is not a unit quaternion (norm {norm})"));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(v.x, v.y, v.z),
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
    ))
}

/// A `TransformStamped`: `child`'s `pose` in `parent` at `stamp` [ns].
pub fn stamped(parent: &str, child: &str, stamp: Stamp, pose: &Isometry3<f64>) -> TransformStamped {
    use crate::msgs::{Header, Quaternion as Q, Time, Transform, Vector3 as V};
    let (t, q) = (pose.translation.vector, pose.rotation);
    TransformStamped {
        header: Header {
            stamp: Time {
                sec: (stamp.div_euclid(1_000_000_000)).clamp(i32::MIN as i64, i32::MAX as i64) as i32,
                nanosec: stamp.rem_euclid(1_000_000_000) as u32,
            },
            frame_id: parent.into(),
        },
        child_frame_id: child.into(),
        transform: Transform {
            translation: V { x: t.x, y: t.y, z: t.z },
            rotation: Q {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        },
    }
}

/// A frame name as tf2 takes it: without a leading `/`.
pub fn frame_name(s: &str) -> &str {
    s.strip_prefix('/').unwrap_or(s)
}

impl TfBuffer {
    /// A buffer keeping `duration` [s] of samples per frame.
    pub fn new(duration: f64) -> Self {
        TfBuffer {
            duration: (duration * 1e9) as Stamp,
            names: Vec::new(),
            ids: HashMap::new(),
            links: Vec::new(),
        }
    }

    pub fn set_duration(&mut self, duration: f64) {
        self.duration = (duration * 1e9) as Stamp;
    }

    /// Forgets every transform (the clock jumped back).
    pub fn clear(&mut self) {
        *self = TfBuffer::new(seconds(self.duration));
    }

    /// Number of frames known.
    pub fn frames(&self) -> usize {
        self.names.len()
    }

    fn id(&mut self, name: &str) -> usize {
        if let Some(&k) = self.ids.get(name) {
            return k;
        }
        self.names.push(name.to_string());
        self.links.push(None);
        self.ids.insert(name.to_string(), self.names.len() - 1);
        self.names.len() - 1
    }

    /// Adds one transform (from `/tf_static` when `is_static`). A refused one changes nothing.
    pub fn insert(&mut self, t: &TransformStamped, is_static: bool) -> Result<(), TfError> {
        let (parent, child) = (frame_name(&t.header.frame_id), frame_name(&t.child_frame_id));
        let invalid = |reason: String| TfError::Invalid {
            parent: parent.to_string(),
            child: child.to_string(),
            reason,
        };
        if parent.is_empty() || child.is_empty() {
            return Err(invalid("a frame id is empty".into()));
        }
        if parent.len() > MAX_FRAME_NAME || child.len() > MAX_FRAME_NAME {
            return Err(invalid(format!("a frame id is longer than {MAX_FRAME_NAME} bytes")));
        }
        if parent == child {
            return Err(invalid("a frame cannot be its own parent".into()));
        }
        if t.header.stamp.nanosec >= 1_000_000_000 {
            return Err(invalid(format!(
                "stamp nanosec {} is not below 1e9",
                t.header.stamp.nanosec
            )));
        }
        let pose = isometry(&t.transform).map_err(invalid)?;
        let new_frames = usize::from(!self.ids.contains_key(parent)) + usize::from(!self.ids.contains_key(child));
        if self.names.len() + new_frames > MAX_FRAMES {
            return Err(invalid(format!("the buffer holds {MAX_FRAMES} frames already")));
        }
        let stamp = t.header.stamp.sec as Stamp * 1_000_000_000 + t.header.stamp.nanosec as Stamp;
        let (p, c) = (self.id(parent), self.id(child));
        let duration = self.duration;
        let link = &mut self.links[c];
        match link {
            Some(l) if l.parent == p && !l.is_static && !is_static => {
                let newest = l.samples.back().map_or(Stamp::MIN, |s| s.0);
                if stamp < newest.saturating_sub(duration) {
                    return Err(invalid(format!(
                        "stamp {:.6} s is older than the buffer ({:.6} s behind the newest, {:.6} s)",
                        seconds(stamp),
                        seconds(newest - stamp),
                        seconds(newest)
                    )));
                }
                let k = l.samples.partition_point(|s| s.0 < stamp);
                match l.samples.get_mut(k) {
                    Some(s) if s.0 == stamp => s.1 = pose,
                    _ => l.samples.insert(k, (stamp, pose)),
                }
                let newest = l.samples.back().map_or(stamp, |s| s.0);
                while l.samples.len() > MAX_SAMPLES
                    || l.samples.front().is_some_and(|s| s.0 < newest.saturating_sub(duration))
                {
                    l.samples.pop_front();
                }
            }
            _ => {
                *link = Some(Link {
                    parent: p,
                    is_static,
                    samples: VecDeque::from([(stamp, pose)]),
                })
            }
        }
        Ok(())
    }

    /// The frames from `frame` up to its root, with the root last.
    fn chain(&self, frame: usize) -> Result<Vec<usize>, TfError> {
        let mut out = vec![frame];
        let mut f = frame;
        while let Some(l) = &self.links[f] {
            f = l.parent;
            if out.len() > self.names.len() {
                return Err(TfError::Loop(self.names[f].clone()));
            }
            out.push(f);
        }
        Ok(out)
    }

    /// The pose of frame `f` in its parent at `t` (interpolated); `nearest`: a time outside the
    /// samples held takes the nearest one instead of an extrapolation error.
    fn link_at(&self, f: usize, t: Stamp, nearest: bool) -> Result<Isometry3<f64>, TfError> {
        let l = self.links[f]
            .as_ref()
            .expect("a frame of a chain below its root has a link");
        let s = &l.samples;
        if l.is_static {
            return Ok(s[0].1);
        }
        let (oldest, newest) = (s[0].0, s[s.len() - 1].0);
        let t = if nearest { t.clamp(oldest, newest) } else { t };
        if t > newest {
            return Err(TfError::Future {
                frame: self.names[f].clone(),
                by: seconds(t - newest),
                latest: seconds(newest),
                requested: seconds(t),
            });
        }
        if t < oldest {
            return Err(TfError::Past {
                frame: self.names[f].clone(),
                by: seconds(oldest - t),
                oldest: seconds(oldest),
                requested: seconds(t),
            });
        }
        let k = s.partition_point(|x| x.0 < t);
        let (t1, p1) = s[k];
        if t1 == t || k == 0 {
            return Ok(p1);
        }
        let (t0, p0) = s[k - 1];
        Ok(p0.lerp_slerp(&p1, (t - t0) as f64 / (t1 - t0) as f64))
    }

    /// The latest stamp every dynamic link of `frames` has (`None`: all static).
    fn latest_common(&self, frames: &[usize]) -> Option<Stamp> {
        frames
            .iter()
            .filter_map(|&f| self.links[f].as_ref())
            .filter(|l| !l.is_static)
            .map(|l| l.samples[l.samples.len() - 1].0)
            .min()
    }

    /// The pose of `source` in `target` at `stamp` (`None` = the latest time the path has):
    /// `p_target = T · p_source`. Also returns the stamp used (`None` when the path is static).
    pub fn lookup(
        &self,
        target: &str,
        source: &str,
        stamp: Option<Stamp>,
    ) -> Result<(Isometry3<f64>, Option<Stamp>), TfError> {
        self.lookup_with(target, source, stamp, false)
    }

    /// As [`TfBuffer::lookup`], but each link of the path outside the samples it holds takes
    /// its nearest sample (no extrapolation errors): for following a robot whose transforms
    /// come a little late or unevenly.
    pub fn lookup_nearest(&self, target: &str, source: &str, stamp: Stamp) -> Result<Isometry3<f64>, TfError> {
        self.lookup_with(target, source, Some(stamp), true).map(|(p, _)| p)
    }

    fn lookup_with(
        &self,
        target: &str,
        source: &str,
        stamp: Option<Stamp>,
        nearest: bool,
    ) -> Result<(Isometry3<f64>, Option<Stamp>), TfError> {
        let (target, source) = (frame_name(target), frame_name(source));
        let id = |n: &str| {
            self.ids
                .get(n)
                .copied()
                .ok_or_else(|| TfError::UnknownFrame(n.to_string()))
        };
        let (s, g) = (id(source)?, id(target)?);
        if s == g {
            return Ok((Isometry3::identity(), stamp));
        }
        let (up_s, up_g) = (self.chain(s)?, self.chain(g)?);
        let Some((i, j)) = up_s
            .iter()
            .enumerate()
            .find_map(|(i, f)| up_g.iter().position(|h| h == f).map(|j| (i, j)))
        else {
            return Err(TfError::NotConnected {
                source_frame: source.to_string(),
                target: target.to_string(),
                source_root: self.names[*up_s.last().unwrap()].clone(),
                target_root: self.names[*up_g.last().unwrap()].clone(),
            });
        };
        // The links below the common ancestor on both sides.
        let path: Vec<usize> = up_s[..i].iter().chain(&up_g[..j]).copied().collect();
        let t = stamp.or_else(|| self.latest_common(&path));
        let at = |f: usize| match t {
            Some(t) => self.link_at(f, t, nearest),
            None => self.link_at(f, Stamp::MAX, false), // every link static
        };
        let mut source_in_ancestor = Isometry3::identity();
        for &f in up_s[..i].iter().rev() {
            source_in_ancestor *= at(f)?;
        }
        let mut target_in_ancestor = Isometry3::identity();
        for &f in up_g[..j].iter().rev() {
            target_in_ancestor *= at(f)?;
        }
        Ok((target_in_ancestor.inverse() * source_in_ancestor, t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Header, Quaternion as Q, Time, Transform, Vector3 as V};
    use nalgebra::{Point3, Vector3};

    fn tf(parent: &str, child: &str, t: f64, xyz: [f64; 3], yaw: f64) -> TransformStamped {
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        TransformStamped {
            header: Header {
                stamp: Time::from_seconds(t),
                frame_id: parent.into(),
            },
            child_frame_id: child.into(),
            transform: Transform {
                translation: V {
                    x: xyz[0],
                    y: xyz[1],
                    z: xyz[2],
                },
                rotation: Q {
                    x: q.i,
                    y: q.j,
                    z: q.k,
                    w: q.w,
                },
            },
        }
    }

    const S: Stamp = 1_000_000_000;

    #[test]
    fn chains_through_the_common_ancestor_and_interpolates() {
        let mut b = TfBuffer::new(10.0);
        b.insert(&tf("world", "base", 0.0, [1.0, 0.0, 0.0], 0.0), true).unwrap();
        b.insert(&tf("base", "hand", 1.0, [0.0, 0.0, 1.0], 0.0), false).unwrap();
        b.insert(
            &tf("base", "hand", 2.0, [0.0, 0.0, 2.0], std::f64::consts::FRAC_PI_2),
            false,
        )
        .unwrap();
        b.insert(&tf("hand", "finger", 0.0, [0.1, 0.0, 0.0], 0.0), true)
            .unwrap();
        // Halfway: hand at z = 1.5 (linear), yawed by 45° (slerp); the finger 0.1 m along the
        // hand's x axis.
        let (p, used) = b.lookup("world", "finger", Some(3 * S / 2)).unwrap();
        assert_eq!(used, Some(3 * S / 2));
        let c = std::f64::consts::FRAC_1_SQRT_2;
        let expected = Point3::new(1.0 + 0.1 * c, 0.1 * c, 1.5);
        assert!((p * Point3::origin() - expected).norm() < 1e-12, "{p}");
        // The inverse lookup, and one between two branches.
        b.insert(&tf("world", "cam", 0.0, [0.0, 2.0, 0.0], 0.0), true).unwrap();
        let (q, _) = b.lookup("finger", "world", Some(3 * S / 2)).unwrap();
        assert!(
            (q * p)
                .to_homogeneous()
                .relative_eq(&nalgebra::Matrix4::identity(), 1e-12, 1e-12)
        );
        let (r, _) = b.lookup("cam", "finger", Some(3 * S / 2)).unwrap();
        assert!((r * Point3::origin() - (expected - Vector3::new(0.0, 2.0, 0.0))).norm() < 1e-12);
        // Latest (stamp 0): the newest sample of the one dynamic link.
        let (l, used) = b.lookup("world", "hand", None).unwrap();
        assert_eq!(used, Some(2 * S));
        assert!((l.translation.vector - Vector3::new(1.0, 0.0, 2.0)).norm() < 1e-12);
        // A static path is good at any time.
        assert!(b.lookup("world", "cam", Some(1000 * S)).is_ok());
    }

    #[test]
    fn errors_name_the_cause() {
        let mut b = TfBuffer::new(1.0);
        b.insert(&tf("world", "hand", 5.0, [0.0; 3], 0.0), false).unwrap();
        b.insert(&tf("world", "hand", 6.0, [0.0; 3], 0.0), false).unwrap();
        b.insert(&tf("odom", "robot", 0.0, [0.0; 3], 0.0), true).unwrap();
        match b.lookup("world", "hand", Some(6 * S + S / 4)) {
            Err(TfError::Future { by, .. }) => assert!((by - 0.25).abs() < 1e-9),
            other => panic!("{other:?}"),
        }
        match b.lookup("world", "hand", Some(4 * S)) {
            Err(TfError::Past { by, .. }) => assert!((by - 1.0).abs() < 1e-9),
            other => panic!("{other:?}"),
        }
        // Following takes the nearest sample instead: the newest ahead, the oldest behind.
        let z = |t: Stamp| b.lookup_nearest("world", "hand", t).map(|p| p.translation.vector.x);
        assert_eq!((z(99 * S), z(S)), (Ok(0.0), Ok(0.0)));
        assert!(b.lookup_nearest("world", "nowhere", 6 * S).is_err());
        assert_eq!(
            b.lookup("world", "nowhere", None).unwrap_err(),
            TfError::UnknownFrame("nowhere".into())
        );
        assert!(matches!(
            b.lookup("world", "robot", None),
            Err(TfError::NotConnected { .. })
        ));
        // Older than the buffer behind the newest: refused; samples beyond it were dropped.
        assert!(b.insert(&tf("world", "hand", 4.5, [0.0; 3], 0.0), false).is_err());
        b.insert(&tf("world", "hand", 7.5, [0.0; 3], 0.0), false).unwrap();
        assert!(matches!(
            b.lookup("world", "hand", Some(6 * S)),
            Err(TfError::Past { .. })
        ));
        // Bad transforms change nothing.
        let mut bad = tf("world", "hand", 8.0, [f64::NAN, 0.0, 0.0], 0.0);
        assert!(b.insert(&bad, false).is_err());
        assert!(
            b.insert(&tf("world", "hand", 8.0, [1e300, 0.0, 0.0], 0.0), false)
                .is_err()
        );
        bad = tf("world", "hand", 8.0, [0.0; 3], 0.0);
        bad.transform.rotation.w = 2.0;
        assert!(b.insert(&bad, false).is_err());
        assert!(b.insert(&tf("hand", "hand", 8.0, [0.0; 3], 0.0), false).is_err());
        assert!(b.insert(&tf("", "hand", 8.0, [0.0; 3], 0.0), false).is_err());
        assert_eq!(b.lookup("world", "hand", None).unwrap().1, Some(7 * S + S / 2));
    }

    #[test]
    fn a_loop_is_reported_not_followed() {
        let mut b = TfBuffer::new(10.0);
        b.insert(&tf("a", "b", 0.0, [0.0; 3], 0.0), true).unwrap();
        b.insert(&tf("b", "c", 0.0, [0.0; 3], 0.0), true).unwrap();
        b.insert(&tf("c", "a", 0.0, [0.0; 3], 0.0), true).unwrap();
        b.insert(&tf("x", "y", 0.0, [0.0; 3], 0.0), true).unwrap();
        assert!(matches!(b.lookup("y", "b", None), Err(TfError::Loop(_))));
    }

    #[test]
    fn the_buffer_is_bounded() {
        let mut b = TfBuffer::new(3600.0);
        for k in 0..(MAX_SAMPLES as i64 + 50) {
            b.insert(&tf("world", "hand", k as f64 * 1e-3, [0.0; 3], 0.0), false)
                .unwrap();
        }
        let l = b.links[b.ids["hand"]].as_ref().unwrap();
        assert_eq!(l.samples.len(), MAX_SAMPLES);
        for k in 0..MAX_FRAMES - 2 {
            b.insert(&tf("world", &format!("f{k}"), 0.0, [0.0; 3], 0.0), true)
                .unwrap();
        }
        assert_eq!(b.frames(), MAX_FRAMES);
        assert!(b.insert(&tf("world", "one_more", 0.0, [0.0; 3], 0.0), true).is_err());
        assert!(
            b.insert(&tf("world", &"x".repeat(MAX_FRAME_NAME + 1), 0.0, [0.0; 3], 0.0), true)
                .is_err()
        );
    }
}
