//! The scene: planar objects, each a convex region of the x–y plane of its
//! own frame, placed in the table frame, and the nearest-hit ray cast.
//!
//! An object is opaque over its extent unless its material has holes
//! ([`Material::has_holes`], the rubber band): there a ray that meets the
//! object where [`Material::is_opaque_at`] is false goes on to the objects
//! behind.

use geometry::Pose;
use nalgebra::{Point3, Vector3};

use crate::material::{Material, Shade};

/// Nearest ray parameter counted as a hit (rays start at the camera centre).
const MIN_DEPTH: f64 = 1e-6;
/// Objects are clipped at this depth (metres) before their image is bounded:
/// parts closer than 1 mm to the camera centre are not rendered.
const NEAR_CLIP_M: f64 = 1e-3;

/// The outline of an object in its local x–y plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// The whole bounding rectangle.
    Rectangle,
    /// The ellipse inscribed in the bounding rectangle.
    Ellipse,
}

/// A convex region of an object's local x–y plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    /// Bounding rectangle corner with the smallest x and y.
    pub min: [f64; 2],
    /// Bounding rectangle corner with the largest x and y.
    pub max: [f64; 2],
    /// Rectangle or inscribed ellipse.
    pub shape: Shape,
}

impl Extent {
    /// The rectangle `[min, max]`.
    pub fn rectangle(min: [f64; 2], max: [f64; 2]) -> Extent {
        Extent {
            min,
            max,
            shape: Shape::Rectangle,
        }
    }

    /// A rectangle of `width × height` centred on the origin.
    pub fn centred(width: f64, height: f64) -> Extent {
        Extent::rectangle([-width / 2.0, -height / 2.0], [width / 2.0, height / 2.0])
    }

    /// An ellipse of diameters `width × height` centred on the origin.
    pub fn ellipse(width: f64, height: f64) -> Extent {
        Extent {
            shape: Shape::Ellipse,
            ..Extent::centred(width, height)
        }
    }

    /// True when local `(x, y)` is inside.
    #[inline]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        if x < self.min[0] || x > self.max[0] || y < self.min[1] || y > self.max[1] {
            return false;
        }
        match self.shape {
            Shape::Rectangle => true,
            Shape::Ellipse => {
                let half_x = 0.5 * (self.max[0] - self.min[0]);
                let half_y = 0.5 * (self.max[1] - self.min[1]);
                let dx = (x - 0.5 * (self.min[0] + self.max[0])) / half_x;
                let dy = (y - 0.5 * (self.min[1] + self.max[1])) / half_y;
                dx * dx + dy * dy <= 1.0
            }
        }
    }
}

/// One opaque, two-sided planar object.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarObject {
    /// What it is, for debugging (`"table"`, `"robot_right/card 2"`, ...).
    pub label: String,
    /// Maps the object's local frame into the table frame; the object lies
    /// in its local z = 0 plane.
    pub table_from_object: Pose,
    /// Its outline in local (x, y).
    pub extent: Extent,
    /// Its albedo as a function of local (x, y).
    pub material: Material,
    /// Multiplies the albedo (shading of faces turned away from the light).
    pub brightness: f32,
    /// The target whose markers this object carries, if any.
    pub carries: Option<String>,
    /// Per-channel (R, G, B) factors of the albedo in colour rendering
    /// ([`crate::render::render_rgb`]): the object's RGB albedo is
    /// `albedo × color`. `[1, 1, 1]` (the default) is a gray object; the gray
    /// path ([`crate::render::render`]) ignores it.
    pub color: [f32; 3],
}

impl PlanarObject {
    /// An object with brightness 1 carrying no target.
    pub fn new(
        label: impl Into<String>,
        table_from_object: Pose,
        extent: Extent,
        material: Material,
    ) -> PlanarObject {
        PlanarObject {
            label: label.into(),
            table_from_object,
            extent,
            material,
            brightness: 1.0,
            carries: None,
            color: [1.0, 1.0, 1.0],
        }
    }

    /// The shaded albedo (material × brightness) at local `(x, y)`.
    #[inline]
    pub fn shade(&self, x: f64, y: f64) -> Shade {
        let shade = self.material.shade(x, y);
        Shade {
            albedo: shade.albedo * self.brightness,
            cell: shade.cell,
        }
    }
}

/// Every object of a scene.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// The objects, in any order (the nearest hit wins).
    pub objects: Vec<PlanarObject>,
}

/// A ray's nearest hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Index of the object in the scene.
    pub object: usize,
    /// Ray parameter: the hit point is `depth · ray` in the camera frame
    /// (the camera-frame z for a ray `(x, y, 1)`).
    pub depth: f64,
    /// The hit point in the object's local (x, y).
    pub local: [f64; 2],
}

/// One object as seen from a camera: the rigid map from camera to object
/// coordinates, for ray casting.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ViewObject {
    /// Rows of the rotation `object_from_camera`.
    pub rows: [[f64; 3]; 3],
    /// The camera centre in object coordinates.
    pub centre: [f64; 3],
    pub extent: Extent,
}

impl ViewObject {
    /// `(object_from_camera rotation) · ray`.
    #[inline]
    pub fn rotate(&self, x: f64, y: f64, z: f64) -> [f64; 3] {
        let r = &self.rows;
        [
            r[0][0] * x + r[0][1] * y + r[0][2] * z,
            r[1][0] * x + r[1][1] * y + r[1][2] * z,
            r[2][0] * x + r[2][1] * y + r[2][2] * z,
        ]
    }

    /// Inverse of the ray parameter of the hit of ray `(x, y, 1)` with the
    /// object's (infinite) plane: linear in the ray, positive in front of
    /// the camera, negative or zero when the plane is not hit.
    #[inline]
    pub fn inverse_depth(&self, x: f64, y: f64) -> f64 {
        let r = &self.rows[2];
        -(r[0] * x + r[1] * y + r[2]) / self.centre[2]
    }

    /// Undistorted normalised image coordinates of local point `(x, y, 0)`
    /// (the point must be in front of the camera).
    #[inline]
    pub fn normalised_of_local(&self, local: [f64; 2]) -> [f64; 2] {
        let d = [
            local[0] - self.centre[0],
            local[1] - self.centre[1],
            -self.centre[2],
        ];
        let r = &self.rows;
        // camera = Rᵀ d: the rows of R are the columns of Rᵀ.
        let x = r[0][0] * d[0] + r[1][0] * d[1] + r[2][0] * d[2];
        let y = r[0][1] * d[0] + r[1][1] * d[1] + r[2][1] * d[2];
        let z = r[0][2] * d[0] + r[1][2] * d[1] + r[2][2] * d[2];
        [x / z, y / z]
    }

    /// Local (x, y) where ray `(x, y, 1)` meets the plane, given its inverse
    /// depth (> 0).
    #[inline]
    pub fn local_at(&self, x: f64, y: f64, inverse_depth: f64) -> [f64; 2] {
        let r = &self.rows;
        let depth = 1.0 / inverse_depth;
        [
            depth * (r[0][0] * x + r[0][1] * y + r[0][2]) + self.centre[0],
            depth * (r[1][0] * x + r[1][1] * y + r[1][2]) + self.centre[1],
        ]
    }
}

/// A scene prepared for one camera pose.
#[derive(Debug, Clone)]
pub struct SceneView<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// `table_from_camera`.
    pub table_from_camera: Pose,
    pub(crate) objects: Vec<ViewObject>,
}

impl<'a> SceneView<'a> {
    /// Prepares `scene` for a camera at `table_from_camera` (OpenCV camera
    /// frame: x right, y down, z forward).
    pub fn new(scene: &'a Scene, table_from_camera: &Pose) -> SceneView<'a> {
        let objects = scene
            .objects
            .iter()
            .map(|object| {
                let object_from_camera = object.table_from_object.inverse() * table_from_camera;
                let rotation = object_from_camera
                    .rotation
                    .to_rotation_matrix()
                    .into_inner();
                let t = object_from_camera.translation.vector;
                let row = |i: usize| [rotation[(i, 0)], rotation[(i, 1)], rotation[(i, 2)]];
                ViewObject {
                    rows: [row(0), row(1), row(2)],
                    centre: [t.x, t.y, t.z],
                    extent: object.extent,
                }
            })
            .collect();
        SceneView {
            scene,
            table_from_camera: *table_from_camera,
            objects,
        }
    }

    /// The nearest hit of the ray `(x, y, 1)` among the objects `candidates`.
    #[inline]
    pub(crate) fn first_hit_among(&self, candidates: &[u16], x: f64, y: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut best_inverse_depth = 0.0;
        for &index in candidates {
            let object = &self.objects[index as usize];
            let inverse_depth = object.inverse_depth(x, y);
            // Nearer means a larger inverse depth.
            if !(inverse_depth > best_inverse_depth && inverse_depth < 1.0 / MIN_DEPTH) {
                continue;
            }
            let local = object.local_at(x, y, inverse_depth);
            if !object.extent.contains(local[0], local[1])
                || !self.scene.objects[index as usize]
                    .material
                    .is_opaque_at(local[0], local[1])
            {
                continue;
            }
            best_inverse_depth = inverse_depth;
            best = Some(Hit {
                object: index as usize,
                depth: 1.0 / inverse_depth,
                local,
            });
        }
        best
    }

    /// The nearest hit of a ray from the camera centre along `direction`
    /// (camera frame, any length; the hit point is `depth · direction`).
    pub fn first_hit(&self, direction: &Vector3<f64>) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for (index, object) in self.objects.iter().enumerate() {
            let q = object.rotate(direction.x, direction.y, direction.z);
            if q[2] == 0.0 {
                continue;
            }
            let depth = -object.centre[2] / q[2];
            if depth.is_nan() || depth <= MIN_DEPTH || best.is_some_and(|hit| hit.depth <= depth) {
                continue;
            }
            let local = [
                depth * q[0] + object.centre[0],
                depth * q[1] + object.centre[1],
            ];
            if object.extent.contains(local[0], local[1])
                && self.scene.objects[index]
                    .material
                    .is_opaque_at(local[0], local[1])
            {
                best = Some(Hit {
                    object: index,
                    depth,
                    local,
                });
            }
        }
        best
    }

    /// The bounding box `[min_x, min_y, max_x, max_y]` in undistorted
    /// normalised coordinates of the part of object `index` in front of the
    /// camera, or `None` when none of it is.
    pub fn normalised_bounds(&self, index: usize) -> Option<[f64; 4]> {
        let object = &self.scene.objects[index];
        let camera_from_object = self.table_from_camera.inverse() * object.table_from_object;
        let (min, max) = (object.extent.min, object.extent.max);
        let polygon: Vec<Point3<f64>> = [
            [min[0], min[1]],
            [max[0], min[1]],
            [max[0], max[1]],
            [min[0], max[1]],
        ]
        .iter()
        .map(|&[x, y]| camera_from_object * Point3::new(x, y, 0.0))
        .collect();
        // Sutherland–Hodgman against z ≥ NEAR_CLIP_M.
        let mut clipped: Vec<Point3<f64>> = Vec::with_capacity(8);
        for i in 0..polygon.len() {
            let a = polygon[i];
            let b = polygon[(i + 1) % polygon.len()];
            let (a_in, b_in) = (a.z >= NEAR_CLIP_M, b.z >= NEAR_CLIP_M);
            if a_in {
                clipped.push(a);
            }
            if a_in != b_in {
                let s = (NEAR_CLIP_M - a.z) / (b.z - a.z);
                clipped.push(a + (b - a) * s);
            }
        }
        if clipped.is_empty() {
            return None;
        }
        let mut bounds = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for point in clipped {
            let (x, y) = (point.x / point.z, point.y / point.z);
            bounds = [
                bounds[0].min(x),
                bounds[1].min(y),
                bounds[2].max(x),
                bounds[3].max(y),
            ];
        }
        Some(bounds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn card(label: &str, z: f64, size: f64) -> PlanarObject {
        PlanarObject::new(
            label,
            Pose::from_parts(Translation3::new(0.0, 0.0, z), UnitQuaternion::identity()),
            Extent::centred(size, size),
            Material::Uniform { albedo: 0.5 },
        )
    }

    #[test]
    fn nearest_object_wins_and_extent_limits_hits() {
        // Camera 1 m above the table looking down +z of the table frame.
        let scene = Scene {
            objects: vec![card("table", 0.0, 2.0), card("occluder", -0.1, 0.1)],
        };
        let view = SceneView::new(&scene, &Pose::translation(0.0, 0.0, -1.0));
        let hit = view.first_hit(&Vector3::new(0.0, 0.0, 1.0)).expect("hit");
        assert_eq!(hit.object, 1);
        assert!((hit.depth - 0.9).abs() < 1e-12);
        let hit = view.first_hit(&Vector3::new(0.2, 0.0, 1.0)).expect("hit");
        assert_eq!(hit.object, 0);
        assert!((hit.local[0] - 0.2).abs() < 1e-12);
        let among = view.first_hit_among(&[0, 1], 0.0, 0.0).expect("hit");
        assert_eq!(among.object, 1);
        assert!(view.first_hit(&Vector3::new(3.0, 0.0, 1.0)).is_none());
        let bounds = view.normalised_bounds(1).expect("in front");
        assert!((bounds[0] + 0.05 / 0.9).abs() < 1e-12 && (bounds[2] - 0.05 / 0.9).abs() < 1e-12);
    }

    #[test]
    fn ellipse_excludes_its_bounding_box_corners() {
        let extent = Extent::ellipse(0.2, 0.1);
        assert!(extent.contains(0.0, 0.0) && extent.contains(0.099, 0.0));
        assert!(!extent.contains(0.09, 0.045));
    }
}
