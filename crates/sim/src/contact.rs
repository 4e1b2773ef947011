//! The contact test between two cells, doing less of parry's work where it provably, or
//! within a set tolerance, gives the same contacts.
//!
//! rapier tests every pair of colliders whose bounding boxes overlap at every step, and for
//! two convex hulls parry runs GJK (and EPA when they overlap) unless the pair's relative pose
//! moved less than 1 degree and 1 mm since its contacts were computed, in which case it only
//! refreshes their depths. On the benchmark's pile most full tests were redone because a pair
//! had turned by more than that degree (2.1 million of 3.2 million), the rest mostly for pairs
//! that were apart (0.8 million). The [`CellDispatcher`] changes two things:
//!
//! - **Pairs apart.** When the test finds two hulls apart, the dispatcher measures their gap
//!   along GJK's separating direction (a lower bound of their distance) and keeps it with the
//!   pair's pose. While no point of the second hull can have moved relative to the first by
//!   more than that gap less the prediction distance, the pair is still apart and the test is
//!   skipped. The bound is conservative: no contact is missed (rapier only skips a pair that
//!   is apart while it moves less than the prediction distance, 0.05 mm here, as it does not
//!   know the gap).
//! - **Pairs in contact** keep their contacts, depths refreshed, while they turn by less than
//!   [`crate::SimSettings::contact_reuse_degrees`] (default 2) instead of parry's 1 degree.
//!   Polyhedral cells do not roll smoothly, which is what parry's tight bound protects.
//!
//! Everything else is parry's default dispatcher.

use glam::Vec3;
use rapier3d::parry::query::details::NormalConstraints;
use rapier3d::parry::query::{
    ClosestPoints, Contact, ContactManifold, ContactManifoldsWorkspace, DefaultQueryDispatcher,
    NonlinearRigidMotion, PersistentQueryDispatcher, QueryDispatcher, ShapeCastHit,
    ShapeCastOptions, ShapeDistance, ShapeIntersection, TypedWorkspaceData, Unsupported,
    WorkspaceData,
};
use rapier3d::parry::shape::{Shape, ShapeType};
use rapier3d::prelude::{ContactData, ContactManifoldData, Pose};

type Manifold = ContactManifold<ContactManifoldData, ContactData>;

/// What a pair found apart remembers: its relative pose then, its gap, and the radius of the
/// second hull about its origin.
#[derive(Debug, Clone, Copy)]
struct Apart {
    pos12: Pose,
    gap: f32,
    radius2: f32,
}

impl WorkspaceData for Apart {
    fn as_typed_workspace_data(&self) -> TypedWorkspaceData<'_> {
        TypedWorkspaceData::Custom
    }

    fn clone_dyn(&self) -> Box<dyn WorkspaceData> {
        Box::new(*self)
    }
}

impl Apart {
    /// An upper bound of how far any point of the second hull moved, in the first hull's
    /// frame, between `self.pos12` and `pos12`: the translation plus the chord the rotation
    /// sweeps at the hull's radius.
    fn drift(&self, pos12: &Pose) -> f32 {
        let moved = pos12.translation.distance(self.pos12.translation);
        let cos_half = pos12.rotation.dot(self.pos12.rotation).abs().min(1.0);
        let chord = 2.0 * (1.0 - cos_half * cos_half).max(0.0).sqrt();
        moved + self.radius2 * chord
    }
}

/// parry's default dispatcher, with the two changes of the module's description for pairs of
/// convex polyhedra. Install it on rapier's narrow phase.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CellDispatcher {
    /// Cosine of the largest turn for which a pair keeps its contacts.
    reuse_cos: f32,
}

impl CellDispatcher {
    /// Contacts kept while a pair turns by less than `reuse_degrees` (at least parry's 1).
    pub(crate) fn new(reuse_degrees: f32) -> CellDispatcher {
        CellDispatcher { reuse_cos: reuse_degrees.max(1.0).to_radians().cos() }
    }
}

/// Whether both shapes are convex polyhedra.
fn hulls(g1: &dyn Shape, g2: &dyn Shape) -> bool {
    g1.shape_type() == ShapeType::ConvexPolyhedron && g2.shape_type() == ShapeType::ConvexPolyhedron
}

/// The gap between two hulls along `dir` (unit, pointing from the first toward the second, in
/// the first's frame): at most their distance; negative when they overlap along it.
fn gap_along(pos12: &Pose, g1: &dyn Shape, g2: &dyn Shape, dir: Vec3) -> Option<f32> {
    let (s1, s2) = (g1.as_support_map()?, g2.as_support_map()?);
    let far1 = s1.local_support_point(dir).dot(dir);
    let near2 = s2.support_point(pos12, -dir).dot(dir);
    let gap = near2 - far1;
    gap.is_finite().then_some(gap)
}

/// The largest distance of a hull's points from its origin.
fn radius(g: &dyn Shape) -> f32 {
    let aabb = g.compute_local_aabb();
    aabb.mins.abs().max(aabb.maxs.abs()).length()
}

impl PersistentQueryDispatcher<ContactManifoldData, ContactData> for CellDispatcher {
    fn contact_manifolds(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: f32,
        manifolds: &mut Vec<Manifold>,
        workspace: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        if !hulls(g1, g2) {
            return PersistentQueryDispatcher::<ContactManifoldData, ContactData>::contact_manifolds(
                &DefaultQueryDispatcher,
                pos12,
                g1,
                g2,
                prediction,
                manifolds,
                workspace,
            );
        }
        let apart = workspace.as_ref().and_then(|w| w.0.downcast_ref::<Apart>()).copied();
        let had_contacts = manifolds.iter().any(|m| !m.points.is_empty());
        if let Some(apart) = apart
            && !had_contacts
            && apart.drift(pos12) < apart.gap - prediction
        {
            // Still apart: the manifold stays empty.
            return Ok(());
        }
        if manifolds.is_empty() {
            manifolds.push(ContactManifold::new());
        }
        manifolds.truncate(1);
        let manifold = &mut manifolds[0];
        // parry's own coherence test, with the wider angle (the 1 mm slide is parry's).
        if manifold.try_update_contacts_eps(pos12, self.reuse_cos, 1.0e-6) {
            return Ok(());
        }
        DefaultQueryDispatcher
            .contact_manifold_convex_convex(pos12, g1, g2, None, None, prediction, manifold)?;
        // Apart: GJK left its separating direction in the manifold's normal. (GJK also stops,
        // now and then, on a pair farther apart than the prediction distance and reports its
        // closest points; rapier may use those as speculative contacts of a pair closing in,
        // so such a pair is tested again at every step, as without the cache.)
        let apart = manifold.points.is_empty();
        let dir = manifold.local_n1.try_normalize();
        let gap = match dir {
            Some(dir) if apart => gap_along(pos12, g1, g2, dir),
            _ => None,
        };
        match gap.filter(|&g| g > prediction) {
            Some(gap) => match workspace.as_mut().and_then(|w| w.0.downcast_mut::<Apart>()) {
                // The shapes are the same (rapier drops the workspace when one changes).
                Some(kept) => {
                    kept.pos12 = *pos12;
                    kept.gap = gap;
                }
                None => {
                    let now = Apart { pos12: *pos12, gap, radius2: radius(g2) };
                    *workspace = Some(ContactManifoldsWorkspace(Box::new(now)));
                }
            },
            None => *workspace = None,
        }
        Ok(())
    }

    fn contact_manifold_convex_convex(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        normal_constraints1: Option<&dyn NormalConstraints>,
        normal_constraints2: Option<&dyn NormalConstraints>,
        prediction: f32,
        manifold: &mut Manifold,
    ) -> Result<(), Unsupported> {
        DefaultQueryDispatcher.contact_manifold_convex_convex(
            pos12,
            g1,
            g2,
            normal_constraints1,
            normal_constraints2,
            prediction,
            manifold,
        )
    }
}

/// Everything else as parry's default dispatcher answers it.
impl QueryDispatcher for CellDispatcher {
    fn intersection_test(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<ShapeIntersection, Unsupported> {
        DefaultQueryDispatcher.intersection_test(pos12, g1, g2)
    }

    fn distance(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<ShapeDistance, Unsupported> {
        DefaultQueryDispatcher.distance(pos12, g1, g2)
    }

    fn contact(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: f32,
    ) -> Result<Option<Contact>, Unsupported> {
        DefaultQueryDispatcher.contact(pos12, g1, g2, prediction)
    }

    fn closest_points(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        max_dist: f32,
    ) -> Result<ClosestPoints, Unsupported> {
        DefaultQueryDispatcher.closest_points(pos12, g1, g2, max_dist)
    }

    fn cast_shapes(
        &self,
        pos12: &Pose,
        local_vel12: Vec3,
        g1: &dyn Shape,
        g2: &dyn Shape,
        options: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes(pos12, local_vel12, g1, g2, options)
    }

    fn cast_shapes_nonlinear(
        &self,
        motion1: &NonlinearRigidMotion,
        g1: &dyn Shape,
        motion2: &NonlinearRigidMotion,
        g2: &dyn Shape,
        start_time: f32,
        end_time: f32,
        stop_at_penetration: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes_nonlinear(
            motion1,
            g1,
            motion2,
            g2,
            start_time,
            end_time,
            stop_at_penetration,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;
    use rapier3d::parry::shape::SharedShape;
    use tessera_core::Rng;

    /// A random convex cell about 2.5 cm across: a jittered cube's hull.
    fn cell(rng: &mut Rng) -> SharedShape {
        let points: Vec<Vec3> = (0..8)
            .map(|i| {
                let corner = Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, (i >> 2) as f32);
                (corner - 0.5) * 0.025 + rng.normal_vec3(0.002)
            })
            .collect();
        SharedShape::convex_hull(&points).unwrap()
    }

    /// How far apart two hulls are along their best separating axis (face normals and edge
    /// cross products, by brute force): positive if and only if they are disjoint.
    fn separation(a: &dyn Shape, pos12: &Pose, b: &dyn Shape) -> f32 {
        let (a, b) = (a.as_convex_polyhedron().unwrap(), b.as_convex_polyhedron().unwrap());
        let pb: Vec<Vec3> = b.points().iter().map(|&p| pos12.transform_point(p)).collect();
        let mut axes: Vec<Vec3> = a.faces().iter().map(|f| f.normal).collect();
        axes.extend(b.faces().iter().map(|f| pos12.rotation * f.normal));
        for ea in a.edges() {
            for eb in b.edges() {
                if let Some(n) = ea.dir.cross(pos12.rotation * eb.dir).try_normalize() {
                    axes.push(n);
                }
            }
        }
        let span = |points: &[Vec3], n: Vec3| {
            points
                .iter()
                .fold((f32::MAX, f32::MIN), |(lo, hi), p| (lo.min(p.dot(n)), hi.max(p.dot(n))))
        };
        axes.iter()
            .map(|&n| {
                let ((alo, ahi), (blo, bhi)) = (span(a.points(), n), span(&pb, n));
                (blo - ahi).max(alo - bhi)
            })
            .fold(f32::MIN, f32::max)
    }

    fn random_turn(rng: &mut Rng, most_radians: f32) -> Quat {
        Quat::from_axis_angle(rng.unit_vec3(), rng.f32() * most_radians)
    }

    #[test]
    fn drift_bounds_how_far_any_point_of_the_hull_moves() {
        let mut rng = Rng::new(7);
        for _ in 0..1000 {
            let from = Pose::from_parts(rng.normal_vec3(0.05), random_turn(&mut rng, 3.0));
            let to = Pose::from_parts(
                from.translation + rng.normal_vec3(0.003),
                random_turn(&mut rng, 0.3) * from.rotation,
            );
            let apart = Apart { pos12: from, gap: 0.0, radius2: 0.02 };
            let bound = apart.drift(&to);
            for _ in 0..20 {
                let p = rng.unit_vec3() * 0.02 * rng.f32().cbrt();
                let moved = (to * p).distance(from * p);
                assert!(moved <= bound * 1.0001 + 1e-7, "{moved} > {bound}");
            }
        }
    }

    #[test]
    fn a_pair_skipped_as_apart_is_apart_and_one_that_closes_in_is_tested() {
        let dispatcher = CellDispatcher::new(2.0);
        let prediction = 5e-5;
        let mut rng = Rng::new(11);
        let (mut skipped, mut caught, mut retested) = (0, 0, 0);
        for _ in 0..300 {
            let (a, b) = (cell(&mut rng), cell(&mut rng));
            // b beside a, 0.5 to 4 mm beyond touching along a random direction.
            let dir = rng.unit_vec3();
            let mut pos12 = Pose::from_parts(dir * 0.03, random_turn(&mut rng, 3.0));
            for _ in 0..50 {
                let touching =
                    rapier3d::parry::query::contact(&Pose::IDENTITY, &*a, &pos12, &*b, 0.0)
                        .unwrap()
                        .is_some();
                if !touching {
                    break;
                }
                pos12.translation += dir * 0.002;
            }
            pos12.translation += dir * (0.0005 + 0.0035 * rng.f32());
            let (mut manifolds, mut workspace) = (Vec::new(), None);
            dispatcher
                .contact_manifolds(&pos12, &*a, &*b, prediction, &mut manifolds, &mut workspace)
                .unwrap();
            // Kept apart, or (when GJK stopped on a direction along which they do not
            // separate) tested again next time.
            let Some(kept) = workspace.as_ref().and_then(|w| w.0.downcast_ref::<Apart>()).copied()
            else {
                retested += 1;
                continue;
            };
            assert!(manifolds.iter().all(|m| m.points.is_empty()));
            assert!(kept.gap > prediction);
            // Small random moves, and then straight into a.
            for step in 0..40 {
                let moved = if step < 20 {
                    Pose::from_parts(
                        pos12.translation + rng.normal_vec3(0.0005),
                        random_turn(&mut rng, 0.03) * pos12.rotation,
                    )
                } else {
                    Pose::from_parts(
                        pos12.translation - dir * 0.001 * (step - 19) as f32,
                        pos12.rotation,
                    )
                };
                let skip = kept.drift(&moved) < kept.gap - prediction;
                let (mut m, mut w) = (manifolds.clone(), workspace.clone());
                dispatcher.contact_manifolds(&moved, &*a, &*b, prediction, &mut m, &mut w).unwrap();
                let found = m.iter().flat_map(|m| &m.points).any(|p| p.dist < prediction);
                // parry's own answer from the same state.
                let (mut d, mut dw) = (manifolds.clone(), None);
                PersistentQueryDispatcher::<ContactManifoldData, ContactData>::contact_manifolds(
                    &DefaultQueryDispatcher,
                    &moved,
                    &*a,
                    &*b,
                    prediction,
                    &mut d,
                    &mut dw,
                )
                .unwrap();
                let default = d.iter().flat_map(|m| &m.points).any(|p| p.dist < prediction);
                if skip {
                    skipped += 1;
                    let apart = separation(&*a, &moved, &*b);
                    assert!(apart > 0.0, "skipped a pair in contact: {apart}");
                    // (parry's GJK, started from the kept direction, sometimes reports a
                    // contact here that the brute-force test rules out, so `default` is not
                    // compared.)
                    assert!(!found);
                } else {
                    caught += usize::from(found);
                    assert_eq!(found, default);
                }
            }
        }
        assert!(
            skipped > 1000 && caught > 1000 && retested < 60,
            "skipped {skipped}, caught {caught}, {retested} pairs not kept apart"
        );
    }

    #[test]
    fn pairs_in_contact_get_the_default_contacts_at_first() {
        let dispatcher = CellDispatcher::new(2.0);
        let mut rng = Rng::new(3);
        for _ in 0..100 {
            let (a, b) = (cell(&mut rng), cell(&mut rng));
            let pos12 = Pose::from_parts(rng.unit_vec3() * 0.022, random_turn(&mut rng, 3.0));
            let (mut ours, mut theirs) = (Vec::new(), Vec::new());
            let (mut w1, mut w2) = (None, None);
            dispatcher.contact_manifolds(&pos12, &*a, &*b, 1e-4, &mut ours, &mut w1).unwrap();
            PersistentQueryDispatcher::<ContactManifoldData, ContactData>::contact_manifolds(
                &DefaultQueryDispatcher,
                &pos12,
                &*a,
                &*b,
                1e-4,
                &mut theirs,
                &mut w2,
            )
            .unwrap();
            let points = |m: &[Manifold]| -> Vec<(Vec3, Vec3, f32)> {
                m.iter()
                    .flat_map(|m| m.points.iter().map(|p| (p.local_p1, p.local_p2, p.dist)))
                    .collect()
            };
            assert_eq!(points(&ours), points(&theirs));
        }
    }
}
