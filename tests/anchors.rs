//! The labels' anchors against an independent projection: lines of sight from pymap3d
//! (`tests/fixtures/geo/site_vectors.json`, made by `make_site_vectors.py`), refraction by
//! its closed form, the ZYX rotation written out as matrices, and DESIGN.md's camera
//! model. The done-when of the foundation issue asks for 0.5 px.

mod support;

use serde_json::Value;
use sightline_core::landmarks::LandmarkDb;
use sightline_render::overlay::{HudText, LabelRecord, OverlayBuilder, OverlayStyle};
use sightline_render::scene::Scene;

type M3 = [[f64; 3]; 3];

fn mul(a: M3, b: M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// R = Rz(yaw) · Ry(pitch) · Rx(roll): rotates camera (FRD) vectors into NED.
fn ned_from_camera(yaw_deg: f64, pitch_deg: f64, roll_deg: f64) -> M3 {
    let (sy, cy) = yaw_deg.to_radians().sin_cos();
    let (sp, cp) = pitch_deg.to_radians().sin_cos();
    let (sr, cr) = roll_deg.to_radians().sin_cos();
    let rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
    let ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]];
    let rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]];
    mul(rz, mul(ry, rx))
}

fn project(
    ned: [f64; 3],
    theta: f64,
    k: f64,
    r: M3,
    w: f64,
    h: f64,
    hfov_deg: f64,
) -> Option<[f64; 2]> {
    let [n, e, d] = ned;
    let horizontal = n.hypot(e);
    let bearing = e.atan2(n);
    // Apparent elevation: geometric + k·θ/2 (standard refraction).
    let elevation = (-d).atan2(horizontal) + 0.5 * k * theta;
    let dir = [elevation.cos() * bearing.cos(), elevation.cos() * bearing.sin(), -elevation.sin()];
    // camera = Rᵀ · ned
    let c: Vec<f64> = (0..3).map(|j| (0..3).map(|i| r[i][j] * dir[i]).sum()).collect();
    if c[0] <= 0.0 {
        return None;
    }
    let f = 0.5 * w / (0.5 * hfov_deg.to_radians()).tan();
    Some([0.5 * w + f * c[1] / c[0], 0.5 * h + f * c[2] / c[0]])
}

/// Distance to the sea horizon from `h` metres, refraction `k` (√(2R'h + h²),
/// R' = R/(1 − k): Bowditch's 3.83 km·√h(m) for k = 0.13).
fn horizon_m(h: f64, k: f64) -> f64 {
    let r = 6_371_008.8 / (1.0 - k);
    if h <= 0.0 { 0.0 } else { (2.0 * r * h + h * h).sqrt() }
}

fn labels_for(site: &str, pose: (f64, f64, f64), k: f64) -> Vec<LabelRecord> {
    let (set, view) = support::site_view(site, pose.0, pose.1, pose.2, (1280, 720));
    let db = LandmarkDb::new(set.landmarks);
    let mut builder =
        OverlayBuilder::new(OverlayStyle { refraction_k: k, ..OverlayStyle::default() });
    let mut scene = Scene::empty();
    let mut labels = Vec::new();
    builder.build(&view, &db, &HudText::default(), 0.0, &mut scene, Some(&mut labels));
    labels
}

#[test]
fn anchors_match_an_independent_projection_to_half_a_pixel() {
    let fixture: Value =
        serde_json::from_str(include_str!("fixtures/geo/site_vectors.json")).expect("parses");
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for (site, data) in fixture["sites"].as_object().expect("sites") {
        let rows = data["landmarks"].as_array().expect("landmarks");
        for k in [0.0, sightline_core::geo::STANDARD_REFRACTION_K] {
            for heading in (0..360).step_by(20) {
                for &(pitch, roll) in &[(0.0, 0.0), (-5.0, 10.0), (4.0, -25.0)] {
                    let pose = (f64::from(heading), pitch, roll);
                    let labels = labels_for(site, pose, k);
                    let r = ned_from_camera(pose.0, pose.1, pose.2);
                    for label in &labels {
                        let row = rows
                            .iter()
                            .find(|r| r["id"] == label.id.as_str())
                            .expect("every label is a fixture landmark");
                        let g = |key: &str| row[key].as_f64().expect("number");
                        let want = project(
                            [g("n_m"), g("e_m"), g("d_m")],
                            g("central_angle_rad"),
                            k,
                            r,
                            1280.0,
                            720.0,
                            40.0,
                        )
                        .expect("a label in view is in front");
                        let err =
                            (label.anchor_px[0] - want[0]).hypot(label.anchor_px[1] - want[1]);
                        worst = worst.max(err);
                        assert!(
                            err < 0.5,
                            "{site} {pose:?} k={k} {}: {:?} vs {want:?}",
                            label.id,
                            label.anchor_px
                        );
                        checked += 1;
                    }
                    // And nothing the independent projection puts well inside the image,
                    // and the earth does not hide, is missing from the labels.
                    let eye_h = data["height_m"].as_f64().expect("height");
                    for row in rows {
                        let g = |key: &str| row[key].as_f64().expect("number");
                        let range = (g("n_m").powi(2) + g("e_m").powi(2) + g("d_m").powi(2)).sqrt();
                        if range > horizon_m(eye_h, k) + horizon_m(g("h_m"), k) {
                            continue;
                        }
                        if let Some([u, v]) = project(
                            [g("n_m"), g("e_m"), g("d_m")],
                            g("central_angle_rad"),
                            k,
                            r,
                            1280.0,
                            720.0,
                            40.0,
                        ) && (1.0..1279.0).contains(&u)
                            && (1.0..719.0).contains(&v)
                        {
                            assert!(
                                labels
                                    .iter()
                                    .any(|l| l.id == row["id"].as_str().unwrap_or_default()),
                                "{site} {pose:?}: {} in view but not listed",
                                row["id"]
                            );
                        }
                    }
                }
            }
        }
    }
    assert!(checked > 500, "{checked} anchors checked");
    eprintln!("{checked} anchors checked, worst {worst:.2e} px");
}
