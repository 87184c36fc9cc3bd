//! The IMU mounting: the rotation from the IMU frame to the base frame (forward-left-up) and the
//! lever arm, from `/tf_static` (the transform chain from the IMU's `frame_id` up to the base)
//! or from the `[ros.imu_mount]` table (roll, pitch, yaw as `static_transform_publisher` takes
//! them: R = Rz(yaw)·Ry(pitch)·Rx(roll)).
//!
//! Entries within 1e-12 of 0 or ±1 are snapped, so a mounting by right angles is an exact
//! permutation and the IMU values pass through without rounding (Husky: forward = −imu_z,
//! left = −imu_x, up = +imu_y, bit for bit). The lever arm is kept for the record; the estimator
//! has no lever-arm term (at the Husky's 0.3 m and 0.5 rad/s it is 0.08 m/s² of centripetal
//! acceleration, under the accelerometer noise).

use crate::msgs::Transform;
use std::collections::HashMap;

/// A 3×3 rotation, rows.
pub type Mat3 = [[f64; 3]; 3];

/// IMU frame → base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Mount {
    /// v_base = R · v_imu.
    pub r_base_imu: Mat3,
    /// IMU origin in the base frame, m.
    pub lever_arm_m: [f64; 3],
    /// Where it came from (for the run's notes).
    pub source: String,
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

fn apply(a: &Mat3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

fn snap(mut m: Mat3) -> Mat3 {
    for v in m.iter_mut().flatten() {
        for exact in [-1.0, 0.0, 1.0] {
            if (*v - exact).abs() < 1e-12 {
                *v = exact;
            }
        }
    }
    m
}

/// Rotation matrix (rows) of a quaternion `(x, y, z, w)`, normalised first.
pub fn quat_to_mat(x: f64, y: f64, z: f64, w: f64) -> Mat3 {
    let n = (x * x + y * y + z * z + w * w).sqrt();
    let (x, y, z, w) = (x / n, y / n, z / n, w / n);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// R = Rz(yaw)·Ry(pitch)·Rx(roll).
pub fn rpy_to_mat(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Mat3 {
    let (sr, cr) = roll_rad.sin_cos();
    let (sp, cp) = pitch_rad.sin_cos();
    let (sy, cy) = yaw_rad.sin_cos();
    let rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
    let ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]];
    let rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]];
    mul(&rz, &mul(&ry, &rx))
}

/// Frame names compare without a leading `/` (ROS 1 tf allowed one).
pub fn frame_eq(a: &str, b: &str) -> bool {
    a.trim_start_matches('/') == b.trim_start_matches('/')
}

impl Mount {
    /// IMU axes equal to the base axes.
    pub fn identity(source: &str) -> Self {
        Self {
            r_base_imu: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            lever_arm_m: [0.0; 3],
            source: source.into(),
        }
    }

    /// From roll/pitch/yaw (rad) and the lever arm (m).
    pub fn from_rpy(roll_rad: f64, pitch_rad: f64, yaw_rad: f64, lever_arm_m: [f64; 3]) -> Self {
        Self {
            r_base_imu: snap(rpy_to_mat(roll_rad, pitch_rad, yaw_rad)),
            lever_arm_m,
            source: format!(
                "[ros.imu_mount] roll {roll_rad} pitch {pitch_rad} yaw {yaw_rad} rad, lever arm {lever_arm_m:?} m"
            ),
        }
    }

    /// The chain of `/tf_static` transforms from `imu_frame` up to `base_frame` (or, without
    /// one, to the root of the chain), with the frame it reached; `None` when no transform has
    /// the IMU frame as child.
    pub fn from_tf(
        tf: &[Transform],
        imu_frame: &str,
        base_frame: Option<&str>,
    ) -> Option<(Self, String)> {
        let mut r: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut t = [0.0; 3];
        let mut frame = imu_frame.to_string();
        let mut path = vec![frame.clone()];
        // The first transform of each child frame (a lookup per step: a long hostile
        // /tf_static costs linear, not quadratic, time).
        let mut by_child: HashMap<&str, &Transform> = HashMap::with_capacity(tf.len());
        for x in tf {
            by_child.entry(x.child.trim_start_matches('/')).or_insert(x);
        }
        // A chain longer than the number of transforms has a loop.
        for _ in 0..=tf.len() {
            if base_frame.is_some_and(|b| frame_eq(b, &frame)) {
                break;
            }
            let Some(x) = by_child.get(frame.trim_start_matches('/')) else {
                break;
            };
            let q = x.rotation_xyzw;
            let rp = quat_to_mat(q[0], q[1], q[2], q[3]);
            // v_parent = Rp (R v + t) + tp
            let rt = apply(&rp, t);
            t = [0, 1, 2].map(|i| rt[i] + x.translation_m[i]);
            r = mul(&rp, &r);
            frame = x.parent.clone();
            path.push(frame.clone());
        }
        if path.len() == 1 {
            return None;
        }
        let m = Self {
            r_base_imu: snap(r),
            lever_arm_m: t,
            source: format!("/tf_static {}", crate::cut(&path.join(" → "))),
        };
        Some((m, frame))
    }

    /// An IMU-frame vector in the base frame.
    pub fn to_base(&self, v_imu: [f64; 3]) -> [f64; 3] {
        apply(&self.r_base_imu, v_imu)
    }

    /// Base attitude from the IMU orientation (imu → world quaternion `(x, y, z, w)`): (ENU yaw,
    /// pitch nose-up, roll right-side-down), rad. The base axes in the world are
    /// R_world_imu · (rows of R_base_imu).
    pub fn base_attitude(&self, q_xyzw: [f64; 4]) -> (f64, f64, f64) {
        let r = quat_to_mat(q_xyzw[0], q_xyzw[1], q_xyzw[2], q_xyzw[3]);
        let axis = |k: usize| apply(&r, self.r_base_imu[k]);
        let (fwd, left, up) = (axis(0), axis(1), axis(2));
        let yaw = fwd[1].atan2(fwd[0]);
        let pitch = fwd[2].clamp(-1.0, 1.0).asin();
        let roll = left[2].atan2(up[2]);
        (yaw, pitch, roll)
    }
}
