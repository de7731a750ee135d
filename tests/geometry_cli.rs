//! Every test vector of SPEC §7.1 through `hapticd geometry`, in its own process, and
//! the JSON shapes of SPEC §12.1.

mod support;

use support::{field, hapticd, hapticd_json};

const LEN: f64 = 0.002;
const ANG: f64 = 0.01;

fn near(v: &serde_json::Value, key: &str, want: f64, tol: f64) {
    let got = field(v, key);
    assert!(
        (got - want).abs() <= tol,
        "{key}: got {got}, want {want} in {v}"
    );
}

#[test]
fn first_table_in_each_quadrant() {
    for (vx, wz, q, tmin, tmax) in [
        ("0.4", "0.4", 1, 5.7356, 4.8904),
        ("-0.4", "-0.4", 2, -5.8826, -4.8904),
        ("-0.4", "0.4", 3, -5.8826, -4.8904),
        ("0.4", "-0.4", 4, 5.7356, 4.8904),
    ] {
        let v = hapticd_json(&[
            "geometry", "area", "--model", "thesis", "--vx", vx, "--wz", wz,
        ]);
        assert_eq!(v["quadrant"], q);
        near(&v, "r_cor", 0.4090, LEN);
        near(&v, "r_min", 0.1260, LEN);
        near(&v, "r_max", 0.8105, LEN);
        near(&v, "theta_min", tmin, ANG);
        near(&v, "theta_max", tmax, ANG);
    }
}

#[test]
#[allow(clippy::approx_constant)] // −6.280 is the thesis table's θ_min, not −τ
fn second_table_by_radius() {
    let rows = [
        ("0.01", 0.0, 0.514, 5.319, 5.309, -5.498, -5.488),
        ("0.3", 0.017, 0.720, 5.657, 5.611, -5.817, -5.611),
        ("1", 0.717, 1.350, 5.965, 2.882, -6.059, -2.882),
        ("10", 9.717, 10.291, 6.242, 0.397, -6.255, -0.397),
        ("100", 99.717, 100.284, 6.279, 0.041, -6.280, -0.041),
    ];
    for (r, rmin, rmax, fmin, fmax, bmin, bmax) in rows {
        for (q, tmin, tmax) in [
            ("1", fmin, fmax),
            ("4", fmin, fmax),
            ("2", bmin, bmax),
            ("3", bmin, bmax),
        ] {
            let v = hapticd_json(&[
                "geometry",
                "area",
                "--model",
                "thesis",
                "--rcor",
                r,
                "--quadrant",
                q,
            ]);
            near(&v, "r_cor", r.parse().unwrap(), 1e-12);
            near(&v, "r_min", rmin, LEN);
            near(&v, "r_max", rmax, LEN);
            near(&v, "theta_min", tmin, ANG);
            near(&v, "theta_max", tmax, ANG);
        }
    }
    let v = hapticd_json(&[
        "geometry",
        "area",
        "--model",
        "thesis",
        "--rcor",
        "2",
        "--quadrant",
        "4",
    ]);
    near(&v, "r_min", 1.717, LEN);
    near(&v, "r_max", 2.321, LEN);
    near(&v, "theta_min", 6.100, ANG);
    near(&v, "theta_max", 1.700, ANG);
}

#[test]
fn path_lengths_at_r_cor_2_in_quadrant_4() {
    let area = hapticd_json(&[
        "geometry",
        "area",
        "--model",
        "thesis",
        "--rcor",
        "2",
        "--quadrant",
        "4",
    ]);
    let (r_min, r_max) = (field(&area, "r_min"), field(&area, "r_max"));
    let angle = field(&area, "theta_max") - 0.01;
    let mut lengths = Vec::new();
    for (radius, want) in [
        (r_min + 0.01, 2.919),
        ((r_min + r_max) / 2.0, 3.413),
        (r_max - 0.01, 3.907),
    ] {
        // The point at that angle and radius about the quadrant-4 centre (0, −2).
        let at = format!("{},{}", radius * angle.sin(), radius * angle.cos() - 2.0);
        let v = hapticd_json(&[
            "geometry",
            "point",
            "--model",
            "thesis",
            "--rcor",
            "2",
            "--quadrant",
            "4",
            "--at",
            &at,
        ]);
        assert_eq!(v["quadrant"], 4);
        assert_eq!(v["in_area"], true, "{v}");
        near(&v, "radius", radius, LEN);
        near(&v, "angle", angle, ANG);
        near(&v, "path_length", want, LEN);
        lengths.push(field(&v, "path_length"));
    }
    // The first is the nearest.
    assert!(lengths[0] < lengths[1] && lengths[0] < lengths[2]);
}

#[test]
fn exact_point_shape_and_numbers() {
    let v = hapticd_json(&[
        "geometry", "point", "--model", "exact", "--vx", "0.5", "--wz", "0", "--at", "1.5,0.1",
    ]);
    assert_eq!(v["in_path"], true);
    near(&v, "path_length", 1.207, 1e-9);
    near(&v, "ttc", 2.414, 1e-9);
    near(&v, "approach_speed", 0.5, 1e-12);
    let c = v["contact"].as_array().unwrap();
    assert!(
        (c[0].as_f64().unwrap() - 0.293).abs() < 1e-9
            && (c[1].as_f64().unwrap() - 0.1).abs() < 1e-9
    );
    // Sideways and a short horizon: reached, but not within 1 s.
    let v = hapticd_json(&[
        "geometry",
        "point",
        "--model",
        "exact",
        "--vx",
        "0",
        "--vy",
        "0.3",
        "--wz",
        "0",
        "--horizon",
        "1",
        "--at",
        "0,1.283",
    ]);
    assert_eq!(v["in_path"], false);
    near(&v, "path_length", 1.0, 1e-9);
    // Never reached: numbers are null.
    let v = hapticd_json(&[
        "geometry", "point", "--model", "exact", "--vx", "0.5", "--wz", "0", "--at", "-1.5,0",
    ]);
    assert_eq!(v["in_path"], false);
    assert!(v["path_length"].is_null() && v["ttc"].is_null() && v["contact"].is_null());
}

#[test]
fn a_reading_off_the_axis_is_caught_by_the_worst_case() {
    let base = [
        "geometry", "reading", "--sensor", "7", "--range", "1.5", "--vx", "0.4", "--wz", "0.4",
    ];
    let worst = hapticd_json(&[&base[..], &["--bearing", "worst_case"]].concat());
    let axis = hapticd_json(&[&base[..], &["--bearing", "axis"]].concat());
    assert_eq!(worst["in_path"], true, "{worst}");
    assert_eq!(axis["in_path"], false, "{axis}");
    assert!(axis["ttc"].is_null());
    let p = axis["point"].as_array().unwrap();
    assert!((p[0].as_f64().unwrap() - (0.29 + 1.5 * 30f64.to_radians().cos())).abs() < 1e-9);
}

#[test]
fn bad_queries_exit_non_zero_with_the_cause() {
    for (args, cause) in [
        (
            &[
                "geometry",
                "area",
                "--model",
                "thesis",
                "--rcor",
                "1",
                "--quadrant",
                "7",
            ][..],
            "--quadrant",
        ),
        (
            &[
                "geometry", "area", "--model", "exact", "--vx", "1", "--wz", "1",
            ][..],
            "thesis",
        ),
        (
            &[
                "geometry", "reading", "--sensor", "13", "--range", "1", "--vx", "0.3", "--wz", "0",
            ][..],
            "--sensor",
        ),
        (
            &[
                "geometry", "point", "--model", "exact", "--vx", "0.3", "--wz", "0", "--at", "1;2",
            ][..],
            "X,Y",
        ),
    ] {
        let out = hapticd(args);
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(cause), "{args:?}: {err}");
    }
}
