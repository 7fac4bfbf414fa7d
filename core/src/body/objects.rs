//! The parameters that apply to each tet and each vertex: the scene's, or their object's own.

use crate::params::{ObjectParams, SimParams};

/// The parameters of each tet's and each vertex's object.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ByObject<'a> {
    scene: ObjectParams,
    own: &'a [ObjectParams],
    tet_object: &'a [u32],
    vertex_object: &'a [u32],
}

impl<'a> ByObject<'a> {
    pub(super) fn new(
        scene: &SimParams,
        own: &'a [ObjectParams],
        tet_object: &'a [u32],
        vertex_object: &'a [u32],
    ) -> Self {
        ByObject {
            scene: ObjectParams::of(scene),
            own,
            tet_object,
            vertex_object,
        }
    }

    fn of(&self, label: Option<&u32>) -> &ObjectParams {
        match self.own.get(label.copied().unwrap_or(0) as usize) {
            Some(o) => o,
            None => &self.scene,
        }
    }

    /// The parameters of tet `t`'s object.
    pub(crate) fn tet(&self, t: usize) -> &ObjectParams {
        if self.own.is_empty() {
            &self.scene
        } else {
            self.of(self.tet_object.get(t))
        }
    }

    /// The parameters of vertex `v`'s object.
    pub(crate) fn vertex(&self, v: usize) -> &ObjectParams {
        if self.own.is_empty() {
            &self.scene
        } else {
            self.of(self.vertex_object.get(v))
        }
    }

    /// Whether any object has `f`.
    /// The parameters of every tet and vertex, when all share the scene's.
    pub(crate) fn uniform(&self) -> Option<&ObjectParams> {
        self.own.is_empty().then_some(&self.scene)
    }

    pub(crate) fn any(&self, f: impl Fn(&ObjectParams) -> bool) -> bool {
        if self.own.is_empty() {
            f(&self.scene)
        } else {
            self.own.iter().any(f)
        }
    }
}
