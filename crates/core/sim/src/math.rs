//! Quaternion and frame helpers (MuJoCo order w, x, y, z).

/// Rotates `v` by the inverse of unit quaternion `q`: a world vector seen from the body frame.
pub fn quat_rotate_inverse(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let conj = [w, -x, -y, -z];
    quat_rotate(conj, v)
}

/// Rotates `v` by unit quaternion `q`: a body vector seen from the world frame.
pub fn quat_rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    // t = 2 * cross(q.xyz, v); v' = v + w * t + cross(q.xyz, t)
    let t = [
        2.0 * (y * v[2] - z * v[1]),
        2.0 * (z * v[0] - x * v[2]),
        2.0 * (x * v[1] - y * v[0]),
    ];
    [
        v[0] + w * t[0] + (y * t[2] - z * t[1]),
        v[1] + w * t[1] + (z * t[0] - x * t[2]),
        v[2] + w * t[2] + (x * t[1] - y * t[0]),
    ]
}

/// Roll, pitch, yaw (ZYX) of unit quaternion `q`.
pub fn quat_to_euler(q: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

/// Quaternion of a rotation by `yaw` about world z.
pub fn yaw_quat(yaw: f64) -> [f64; 4] {
    [(yaw * 0.5).cos(), 0.0, 0.0, (yaw * 0.5).sin()]
}

/// Wraps an angle to [-pi, pi).
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn norm(q: [f64; 4]) -> [f64; 4] {
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        q.map(|x| x / n)
    }

    proptest! {
        #[test]
        fn rotate_then_inverse_is_identity(
            w in -1.0f64..1.0, x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0,
            v in prop::array::uniform3(-10.0f64..10.0),
        ) {
            prop_assume!(w * w + x * x + y * y + z * z > 1e-3);
            let q = norm([w, x, y, z]);
            let back = quat_rotate_inverse(q, quat_rotate(q, v));
            for i in 0..3 { prop_assert!((back[i] - v[i]).abs() < 1e-9); }
        }

        #[test]
        fn yaw_roundtrips_through_euler(yaw in -3.1f64..3.1) {
            let e = quat_to_euler(yaw_quat(yaw));
            prop_assert!((e[2] - yaw).abs() < 1e-9 && e[0].abs() < 1e-9 && e[1].abs() < 1e-9);
        }

        #[test]
        fn wrap_angle_is_in_range(a in -100.0f64..100.0) {
            let w = wrap_angle(a);
            prop_assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&w));
            prop_assert!(((a - w) / std::f64::consts::TAU - ((a - w) / std::f64::consts::TAU).round()).abs() < 1e-9);
        }
    }

    #[test]
    fn gravity_projection_of_a_pitched_base() {
        // Pitched nose-down by 90 degrees about y: world -z seen from the body points along -x... check sign.
        let q = [
            std::f64::consts::FRAC_1_SQRT_2,
            0.0,
            std::f64::consts::FRAC_1_SQRT_2,
            0.0,
        ];
        let g = quat_rotate_inverse(q, [0.0, 0.0, -1.0]);
        assert!(
            (g[0] - 1.0).abs() < 1e-12 && g[1].abs() < 1e-12 && g[2].abs() < 1e-12,
            "{g:?}"
        );
    }
}
